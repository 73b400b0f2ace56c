"""Scene plugin ``gmm-recognizer``: NCC-RANSAC planes and GMM object recognition (Ye et al. 2016, §V)."""
