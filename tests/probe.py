"""A controller that applies nothing and records the link view it receives each step."""

import numpy as np


class ViewProbe:

    linear = True

    def __init__(self, n_vehicles: int):
        self.n = n_vehicles
        self.sender, self.own, self.age = [], [], []

    def init(self, n_runs):
        return None

    def step(self, view, sensors, state):
        self.sender.append(view.sender.copy())
        self.own.append(view.own.copy())
        self.age.append(np.array(view.age, copy=True))
        return np.zeros((view.age.shape[0], self.n)), state
