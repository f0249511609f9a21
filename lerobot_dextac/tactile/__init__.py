"""BioTip visuotactile fingertip: shared equations (sim and real), sim gel model, image rendering,
stereo marker tracking for the real sensor."""
