"""Direction-conditioned locomotion experts trained in MJX, which record the datasets."""
