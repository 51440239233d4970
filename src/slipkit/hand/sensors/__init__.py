"""The hand's finger sensors (paper 001): rows of barometers cast in rubber
(:mod:`.barometer`), turning the world's contact forces into integer pressure counts with
per-sensor gains, read noise and the paper's faulty hardware."""
