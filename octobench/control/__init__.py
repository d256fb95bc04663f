"""octobench.control: the arm-level controller (SPEC 2-3).

The differentiable static map in torch, the energy-shaping cost, the workspace and attention
space, iterative energy shaping (ES) and L-BFGS-B, the activation basis and the pretrained
neural-network energy-shaping controller (NN-ES). torch is imported here and above, never in sim.
"""
