"""The research studies on the experiments' machinery (`einet study attribution|logs|camera-depth|loss-scale`):
what each trained model uses (input swaps, each branch alone, a gate's weights by condition), where it fails
per drive, and two probes of EINet's camera branch. The runs they read are made by the tables
(`einet study learning`, `einet experiments --budget study`); docs/learning.md gives what they found.
"""
