"""Distributed MPC for heterogeneous platoons (Yan et al., J. Adv. Transportation 2020).

This package holds, so far, the vehicle model with its exact feedback linearization and
discretization, and the terminal ingredients of Lemma 1; the DMPC problem itself is to come.
"""
