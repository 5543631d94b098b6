"""The plant: pure functions of (machine, state, input), SI units throughout."""
