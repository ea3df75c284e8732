"""The digital twin: perturbed arms (geometry, gravity, transmission), the tracker rig and its noise,
the ground truth, the paper's experiment."""
