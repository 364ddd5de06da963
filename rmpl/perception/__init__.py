"""Perception beyond the paper: what turns the image into the actor's positions.

    readout   LatentReadout (a linear readout of z), LatentReadoutTransform, PerceivedObstacles
    set_cnn   SetPerception: a CNN reading the obstacle set off the first image
    slots     padding helpers for the env's obstacle slots (repeat / ordered copies)

``rmpl.vision`` holds the paper's beta-VAE; this package builds on it. Submodules are imported
on use.
"""
