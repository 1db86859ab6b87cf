"""rodlift_fmu: the controller and the plant as native FMI 2.0 FMUs (generated C of
``rodlift_drake.model`` plus a hand-written FMI wrapper in ``c/``)."""
