"""The core: scenario files and their validation, the plants, signals, actuators (with the valve-cylinder's
hydraulics) and faults, and the simulation with its one compiled sample pipeline. Knows MuJoCo; writes no
files."""
