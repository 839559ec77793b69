"""Evaluating a trained run on a NUSC-PR split."""
