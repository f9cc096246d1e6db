"""Slip detection from PzE features and proprioception: streaming GRU classifier, classical baseline, training, bag replay."""
