"""Fused probabilities: how likely each candidate is a true object, given what both sensors saw.

Bayesian late fusion of the two streams. A candidate arrives with its own stream's probability
``p`` (the calibrated LiDAR score, or the camera score). The other stream's answer is evidence:

* a **matched pair** scores by the config's ``score_rule`` (the paper's probabilistic OR), as
  its decision does;
* an **unmatched candidate that the other sensor could have seen** (a LiDAR box the camera had in
  view, :func:`~fusion_core.fusion.decisions.camera_could_see`; a camera object whose mask held
  LiDAR points) takes the other stream's silence into account: its odds are multiplied by the
  likelihood ratio of no confirmation, ``(1 − d) / (1 − f)``, with ``d`` the other stream's rate
  of confirming a right candidate and ``f`` its rate of confirming a wrong one
  (:class:`ConfirmationRates`);
* an **unmatched candidate the other sensor could not have seen** keeps ``p``: that silence says
  nothing.

A stream's rates are measured on labelled frames kept apart from the evaluation frames
(``scripts/estimate_confirmation_rates.py``) and live in a rates file named by the config
(``camera_rates``, ``lidar_rates``); a class the file does not list, or no file, leaves ``p``
as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fusion_core.settings import NON_NEGATIVE, Range, load_toml, setting

#: a rate is a probability strictly below 1: a sensor that confirmed everything would make its
#: silence infinitely strong evidence
RATE = Range(0, 1, high_open=True)


@dataclass(frozen=True, slots=True)
class ConfirmationRates:
    """How one stream confirms the other's candidates of one class, where it could see them.

    ``detection_rate``: P(it matches the candidate | the candidate is a true object);
    ``false_alarm_rate``: P(it matches the candidate | the candidate is no object);
    ``right`` / ``wrong``: the labelled candidates each rate was measured on (0: not counted, a
    modelled rate or one written by hand).
    """

    detection_rate: float = setting(bounds=RATE)
    false_alarm_rate: float = setting(bounds=RATE)
    right: int = setting(0, NON_NEGATIVE)
    wrong: int = setting(0, NON_NEGATIVE)

    @property
    def silence_likelihood_ratio(self) -> float:
        """P(no match | true) / P(no match | false): below 1 where the stream confirms true
        candidates more often than false ones."""
        return (1.0 - self.detection_rate) / (1.0 - self.false_alarm_rate)


#: a stream's rates by class name, as a rates file gives them
StreamRates = dict[str, ConfirmationRates]


@lru_cache(maxsize=8)
def load_rates(path: str) -> StreamRates:
    """The rates of a rates file (``[CLASS]`` tables of :class:`ConfirmationRates`); an empty
    ``path``: no rates. :class:`~fusion_core.errors.ConfigError` names the file and the key of a
    missing or out-of-range rate."""
    if not path:
        return {}
    return load_toml(Path(path), dict[str, ConfirmationRates], "confirmation rates file")


def posterior(probability: float, likelihood_ratio: float) -> float:
    """The probability ``probability`` updated by evidence of likelihood ratio
    ``likelihood_ratio`` (odds multiplied): p·LR / (p·LR + 1 − p)."""
    weighted = probability * likelihood_ratio
    return weighted / (weighted + (1.0 - probability))


def unconfirmed_probability(
    probability: float, class_name: str, could_see: bool, confirming: StreamRates
) -> float:
    """The fused probability of a candidate the other stream did not match: its own stream's
    ``probability``, updated by the silence of the other stream (``confirming``: its rates)
    where that stream ``could_see`` it."""
    rates = confirming.get(class_name)
    if not could_see or rates is None:
        return probability
    return posterior(probability, rates.silence_likelihood_ratio)
