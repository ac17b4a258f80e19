"""The two studies built from both packages: the demo (every stage from an empty data folder), its report, the
reference results, the profiles' composition and the learning curves."""
