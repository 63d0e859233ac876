"""Distributed MPC for heterogeneous platoons (Yan et al., J. Adv. Transportation 2020).

The vehicle model and its discretization (model), the terminal ingredients of Lemma 1
(terminal), Problem 1 as a cvxpy reference (problem) and as a fast condensed QP on DAQP
with the exact terminal set (fast), and the platoon controller of the engine (controller),
with its waiting mechanism (waiting) and trajectories (trajectories).
"""
