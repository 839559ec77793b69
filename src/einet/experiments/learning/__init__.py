"""The learning study (`einet study learning`): what the models learn on a world dense enough to learn from,
and whether the paper's orderings hold there (docs/learning.md).

OverlapTransformer, LCPR, EINet, EINet-rL and EINet-rC (their CPU presets; OT's tiny one) are trained on the
strict supervised split of the `medium` world's boston-seaport, each with one schedule for every seed
(config.py); validation AR@1 after every epoch gives the learning curves, the last epoch is scored on the test
queries, and the training-free descriptors scored on the same queries are the floor. A second call reuses the
world, the split, the caches, every finished run (an interrupted one resumes) and every score still current.
"""
