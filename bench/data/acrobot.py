"""Acrobot-v1 that runs on numpy 2.

gymnasium 0.29.1's ``rk4`` allocates with ``np.float_``, which numpy 2 removed, so every
``AcrobotEnv.step`` raises.  Rather than pin numpy < 2 (which pandas, pyarrow and minari
refuse) we subclass the environment and integrate the one ``dt`` step it needs with our own
fourth-order Runge-Kutta step on the unchanged ``_dsdt`` dynamics.  Observations, rewards
and termination are those of the upstream environment.
"""

from __future__ import annotations

import numpy as np
from gymnasium.envs.classic_control.acrobot import AcrobotEnv, bound, wrap

ENV_ID = "noisyil/Acrobot-v1"


class PatchedAcrobotEnv(AcrobotEnv):
    """``AcrobotEnv`` whose integrator avoids the removed ``np.float_`` alias."""

    def _rk4_step(self, y0: np.ndarray, dt: float) -> np.ndarray:
        k1 = np.asarray(self._dsdt(y0))
        k2 = np.asarray(self._dsdt(y0 + dt / 2.0 * k1))
        k3 = np.asarray(self._dsdt(y0 + dt / 2.0 * k2))
        k4 = np.asarray(self._dsdt(y0 + dt * k3))
        return y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    def step(self, a):  # noqa: D102 - same contract as AcrobotEnv.step
        assert self.state is not None, "Call reset before using AcrobotEnv object."
        torque = self.AVAIL_TORQUE[a]
        if self.torque_noise_max > 0:
            torque += self.np_random.uniform(-self.torque_noise_max, self.torque_noise_max)
        augmented = np.append(np.asarray(self.state, dtype=np.float64), torque)
        ns = self._rk4_step(augmented, self.dt)[:4]
        ns[0] = wrap(ns[0], -np.pi, np.pi)
        ns[1] = wrap(ns[1], -np.pi, np.pi)
        ns[2] = bound(ns[2], -self.MAX_VEL_1, self.MAX_VEL_1)
        ns[3] = bound(ns[3], -self.MAX_VEL_2, self.MAX_VEL_2)
        self.state = ns
        terminated = self._terminal()
        reward = -1.0 if not terminated else 0.0
        if self.render_mode == "human":
            self.render()
        return self._get_ob(), reward, terminated, False, {}
