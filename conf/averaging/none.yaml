# @package _global_
# Train, validate, keep and test the raw weights: what every run computed before 22 Dec 2026.
averaging: null
