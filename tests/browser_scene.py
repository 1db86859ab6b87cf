"""Open a Meshcat page (``rodlift_drake.animation``) in headless Chromium (Playwright)
and read its three.js scene: the shared route of the browser tests."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from helpers import require_tool

#: Chromium's executable: Playwright's own download if it has one, else the system's
#: (apt ``chromium``).
SYSTEM_CHROMIUM = ("chromium", "chromium-browser", "google-chrome")


def chromium_executable(sync_api) -> str | None:
    """None: Playwright's own browser; else the system's Chromium on PATH."""
    with sync_api.sync_playwright() as p:
        own = p.chromium.executable_path
    if own and os.path.exists(own):
        return None
    for name in SYSTEM_CHROMIUM:
        path = shutil.which(name)
        if path is not None:
            return path
    require_tool("chromium", "headless browser for the animation tests", available=False)
    return None


SCENE_PROBE = """() => {
  const a = viewer.animator;
  const drake = viewer.scene.getObjectByName('drake');
  const names = {};
  drake.children.forEach(c => { names[c.name] = c.children.map(k => k.name); });
  // world points -> normalised device coordinates of the camera (in view: |x|, |y| <= 1,
  // in front: z < 1)
  viewer.camera.updateMatrixWorld();
  const ndc = (obj) => {
    const v = viewer.camera.position.clone();
    obj.updateMatrixWorld(true);
    v.setFromMatrixPosition(obj.matrixWorld);
    return v.project(viewer.camera).toArray();
  };
  let path = [];
  drake.getObjectByName('path').traverse(o => {
    if (o.type === 'Line') {
      const pos = o.geometry.attributes.position;
      o.updateMatrixWorld(true);
      for (let i = 0; i < pos.count; i++) {
        const v = viewer.camera.position.clone();
        v.set(pos.getX(i), pos.getY(i), pos.getZ(i)).applyMatrix4(o.matrixWorld);
        path.push(v.project(viewer.camera).toArray());
      }
    }
  });
  // the corners of each obstacle's box (its meshes' bounding boxes in the world)
  const obstacles = [];
  const group = drake.getObjectByName('obstacles');
  if (group) group.children.forEach(o => {
    const corners = [];
    o.traverse(k => {
      if (k.type === 'Mesh') {
        k.geometry.computeBoundingBox();
        k.updateMatrixWorld(true);
        const b = k.geometry.boundingBox;
        for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y])
          for (const z of [b.min.z, b.max.z]) {
            const v = viewer.camera.position.clone();
            v.set(x, y, z).applyMatrix4(k.matrixWorld);
            corners.push(v.project(viewer.camera).toArray());
          }
      }
    });
    obstacles.push(corners);
  });
  const uav = drake.getObjectByName('uav');
  const world = uav.getWorldPosition(viewer.camera.position.clone()).toArray();
  return {names, duration: a.duration, time: a.time, playing: a.playing,
          slider: a.time_scrubber ? [a.time_scrubber.__min, a.time_scrubber.__max] : null,
          uav_ndc: ndc(uav), uav_world: world, path_ndc: path, obstacles_ndc: obstacles,
          canvas: [viewer.renderer.domElement.width, viewer.renderer.domElement.height]};
}"""


def open_scene(html: Path, screenshot: Path | None = None, seek: float = 0.0) -> dict[str, Any]:
    """Load ``html`` headless, stop the animation at ``seek`` seconds, and return the
    scene probe (``SCENE_PROBE``), the page errors, the pixel spread of a screenshot
    (saved to ``screenshot`` if given) and the animation's rate against the wall
    clock (over 1.2 s of wall time from t = 0: the run must last longer)."""
    sync_api = require_tool(
        "playwright.sync_api", "drives headless Chromium for the animation", module=True
    )
    import numpy as np
    from matplotlib.image import imread

    exe = chromium_executable(sync_api)
    errors: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 800, "height": 600})
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(html.resolve().as_uri())
        page.wait_for_function(
            "() => typeof viewer !== 'undefined' && viewer.animator.duration > 0", timeout=30000
        )
        # simulated over wall-clock time between two animation frames 1.2 s apart, the
        # first a few frames after play (whose first frame catches up the clock's delta)
        rate = page.evaluate(
            """async () => {
              const a = viewer.animator;
              const frame = () => new Promise(r => requestAnimationFrame(() => r(
                [a.actions[0].time, performance.now() / 1000])));
              a.seek(0); a.play();
              await frame(); await frame();
              const [s0, t0] = await frame();
              await new Promise(r => setTimeout(r, 1200));
              const [s1, t1] = await frame();
              return (s1 - s0) / (t1 - t0);
            }"""
        )
        page.evaluate(f"() => {{ viewer.animator.pause(); viewer.animator.seek({seek}); }}")
        page.wait_for_timeout(300)
        probe = page.evaluate(SCENE_PROBE)
        shot = screenshot or html.with_suffix(".png")
        page.screenshot(path=str(shot))
        browser.close()
    pixels = imread(shot)[..., :3]
    probe.update(
        errors=errors, rate=rate, pixel_std=float(np.std(pixels.reshape(-1, 3), axis=0).max())
    )
    return probe


def in_view(ndc) -> bool:
    """A projected point inside the camera's frame and in front of it."""
    x, y, z = ndc
    return abs(x) <= 1.0 and abs(y) <= 1.0 and z < 1.0
