"""Distributed MPC for heterogeneous platoons (Yan et al., J. Adv. Transportation 2020).

The vehicle model with its exact feedback linearization and discretization (model), the
terminal ingredients of Lemma 1 (terminal), Problem 1 as a cvxpy reference (problem) and
as a fast condensed QP on DAQP with the exact terminal set (fast), and the delay-free
platoon of Section 5.1 (simulate).
"""
