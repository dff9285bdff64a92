"""FuzzyDSCController and MotionReference: control laws, reference profiles and their FMUs."""
