//! rt-loop: the 1 kHz hard real-time process (thesis §8–§9).
