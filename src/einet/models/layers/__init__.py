"""Building blocks shared by EINet and the baselines."""
