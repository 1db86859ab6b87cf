"""Independent verification of the model for a user's own constants.

``verify_model(params, system)`` compares the model's vector field (9b)-(11) and
internal force (6a) with a Drake ``MultibodyPlant`` of the two bodies and the
ball joint, built in code from first principles (``rodlift_drake.verify.multibody``,
which shares no formula with ``rodlift_drake.model``), on random constrained
states and inputs. ``rodlift verify SCENARIO`` does it for a scenario's plant and
controller constants.
"""

from rodlift_drake.verify.check import VerificationReport, verify_model

__all__ = ["VerificationReport", "verify_model"]
