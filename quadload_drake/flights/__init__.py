"""The flights (paper §II-D, §IV): the vehicle half every flight shares, the identification
flight, the window flight with its trackers, and the referee that judges a flight after it."""
