"""The evaluation protocol: every policy meets the same seeds and noise draws, scored with CIs."""
