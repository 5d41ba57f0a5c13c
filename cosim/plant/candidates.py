"""Which of an FMU's variables carries each contract signal: candidates ranked by name, description and unit.

A plant from another tool names its variables its own way (Fossen's simulator: ``u_control[1]``
"stern plane command", ``nu[2]`` "heave velocity", ``eta[4]`` "pitch angle"), so a guess by
name alone picks the rudder for the fin and the surge for the heave. Each contract signal
(:mod:`cosim.contract`) has a vocabulary here: the words that say what it is, phrases that say
it exactly, and words that say it is something else (another axis, another actuator). A
variable of the right causality and type scores by

* its **description** and its **name**, split into words (``u_control[1]`` is ``u control 1``,
  ``pitchRate`` ``pitch rate``): +3 for each word of the vocabulary in the description, +2 in
  the name, +4 for a phrase in the description, +3 in the name, -4 for each word against;
* its **unit**: +1 the contract's, +0.5 one the map can convert (``deg`` for ``rad``), -3 one it
  cannot;
* a tie-break of at most 1 for a name close to the contract's (difflib's ratio);
* an initial-state parameter (``w0`` .. ``z0``): +8 when its name is that of the chosen
  output's initial value (``nu0[2]`` for ``nu[2]``, ``heave_velocity_0`` for
  ``heave_velocity``, :func:`initial_names`) and +3 for "initial", "start" or "init".

Candidates scoring at least 1 are listed; a variable is suggested for a signal when it scores at
least 2 and its unit can be mapped, each variable for one signal at most, the best-scoring pairs
first.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from cosim.contract import CONTRACT, INITIAL_STATES, STATES

__all__ = ["Candidate", "initial_names", "rank_candidates", "suggest_map"]

#: A suggestion needs at least this score: one word of the vocabulary with a usable unit.
THRESHOLD = 2.0

_INITIAL_WORDS = frozenset({"initial", "init", "start", "starting"})


@dataclass(frozen=True)
class _Vocabulary:
    words: frozenset[str]
    phrases: tuple[str, ...]
    against: frozenset[str]


def _vocabulary(words: str, phrases: Sequence[str], against: str) -> _Vocabulary:
    return _Vocabulary(frozenset(words.split()), tuple(phrases), frozenset(against.split()))


_OTHER_AXES = "surge sway roll yaw north east heading"
#: What each contract signal is called, and what says it is something else.
VOCABULARY: dict[str, _Vocabulary] = {
    "delta_s": _vocabulary(
        "stern plane planes fin fins elevator dive diving hydroplane delta",
        ("stern plane", "stern planes", "dive plane", "diving plane", "fin angle", "elevator"),
        "rudder propeller thrust rpm bow aileron roll yaw wave force moment",
    ),
    "w": _vocabulary("heave w vertical", ("heave velocity", "heave speed", "vertical velocity"), f"{_OTHER_AXES} wave force disturbance"),
    "q": _vocabulary("pitch q", ("pitch rate", "pitch velocity", "pitch angular velocity"), f"{_OTHER_AXES} heave wave disturbance"),
    "theta": _vocabulary(
        "pitch theta attitude elevation",
        ("pitch angle", "pitch attitude"),
        f"{_OTHER_AXES} rudder stern plane fin wave disturbance command",
    ),
    "z": _vocabulary("depth z down", ("depth",), f"{_OTHER_AXES} altitude wave disturbance pitch"),
    "F_w": _vocabulary("heave w wave disturbance dist force", ("heave force", "wave heave"), _OTHER_AXES),
    "F_q": _vocabulary("pitch q moment torque wave disturbance dist", ("pitch moment", "wave pitch"), _OTHER_AXES),
    "F_theta": _vocabulary("pitch theta wave disturbance dist", (), f"{_OTHER_AXES} moment torque"),
    "F_z": _vocabulary("depth z wave disturbance dist", (), _OTHER_AXES),
}

#: Initial-state parameter names tried for an output named n (or indexed ``base[i]``).
_INITIAL_PATTERNS = ("{n}0", "{n}_0", "{n}_start", "{n}_init", "{n}Start", "{n}_initial", "start_{n}")
_INDEXED = re.compile(r"^(?P<base>.+)\[(?P<index>[^\]]+)\]$")


def initial_names(output: str) -> list[str]:
    """Names an FMU may give the parameter that sets the initial value of ``output``:
    ``heave_velocity0``, ``heave_velocity_0``, ``.._start``, ... and, for an indexed output
    ``nu[2]``, ``nu0[2]``, ``nu_0[2]``, ``nu_start[2]``, ..."""
    names = [p.format(n=output) for p in _INITIAL_PATTERNS]
    match = _INDEXED.match(output)
    if match:
        base, index = match["base"], match["index"]
        names += [p.format(n=base) + f"[{index}]" for p in _INITIAL_PATTERNS]
    return list(dict.fromkeys(names))


def _words(text: str | None) -> list[str]:
    """Lower-case words of a name or description: split at non-letters and camelCase."""
    if not text:
        return []
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", text)
    return [w for w in re.split(r"[^A-Za-z0-9]+", spaced.lower()) if w]


@dataclass(frozen=True)
class Candidate:
    """A variable that may carry a contract signal.

    Attributes
    ----------
    contract
        The contract name.
    name, unit, description
        The FMU's variable, its declared unit (normalised) and description.
    score
        How well it fits (see the module docstring).
    convertible
        Whether the map can take its unit (the contract's, none, or a known conversion).
    reasons
        The words that counted, for a reader.
    """

    contract: str
    name: str
    unit: str | None
    description: str | None
    score: float
    convertible: bool
    reasons: tuple[str, ...] = ()

    @property
    def entry(self) -> str | None:
        """The ``plant.map`` entry, if the map can take this variable: ``delta_s: fin`` or
        ``theta: {name: pitch_deg, unit: deg}``."""
        if not self.convertible:
            return None
        expected = CONTRACT[self.contract][1]
        if self.unit in (None, expected):
            return f"{self.contract}: {_yaml_scalar(self.name, flow=False)}"
        return f"{self.contract}: {{name: {_yaml_scalar(self.name, flow=True)}, unit: {self.unit}}}"


def _yaml_scalar(text: str, *, flow: bool) -> str:
    """``text`` as YAML reads it back, in a block mapping or (``flow``) inside ``{...}``:
    plain where it can be (``u_control[1]`` in a block), else double-quoted."""
    import json

    import yaml

    try:
        if yaml.safe_load(f"{{k: {text}}}" if flow else f"k: {text}") == {"k": text}:
            return text
    except yaml.YAMLError:
        pass
    return json.dumps(text)


def _unit_fit(contract: str, unit: str | None) -> tuple[float, bool]:
    from cosim.plant.mapping import CONVERSIONS

    expected = CONTRACT[contract][1]
    if unit is None:
        return 0.0, True
    if unit == expected:
        return 1.0, True
    if (expected, unit) in CONVERSIONS:
        return 0.5, True
    return -3.0, False


def _score(contract: str, variable: Mapping[str, Any], *, linked: Iterable[str] = ()) -> Candidate:
    """How well ``variable`` fits ``contract`` (the vocabulary of an initial state is its state's)."""
    from cosim.plant.mapping import normalized_unit

    state = contract[:-1] if contract in INITIAL_STATES else contract
    vocabulary = VOCABULARY[state]
    name, description = str(variable["name"]), variable.get("description")
    in_name, in_description = set(_words(name)), set(_words(description))
    name_text, description_text = " ".join(_words(name)), " ".join(_words(description))
    reasons: list[str] = []
    score = 0.0
    for word in sorted(vocabulary.words & in_description):
        score += 3.0
        reasons.append(word)
    for word in sorted(vocabulary.words & in_name - in_description):
        score += 2.0
        reasons.append(word)
    phrase = next((p for p in vocabulary.phrases if f" {p} " in f" {description_text} "), None)
    if phrase is not None:
        score += 4.0
        reasons.append(f'"{phrase}"')
    elif any(f" {p} " in f" {name_text} " for p in vocabulary.phrases):
        score += 3.0
    against = sorted(vocabulary.against & (in_name | in_description))
    score -= 4.0 * len(against)
    reasons += [f"not {word}" for word in against]
    unit = normalized_unit(variable.get("unit"))
    fit, convertible = _unit_fit(contract, unit)
    score += fit
    if contract in INITIAL_STATES:
        if name in linked:
            score += 8.0
            reasons.append("initial value of the output")
        if _INITIAL_WORDS & (in_name | in_description):
            score += 3.0
        elif name not in linked:
            score -= 3.0  # a parameter that does not say it is an initial value
    score += difflib.SequenceMatcher(None, contract, name).ratio()
    return Candidate(contract, name, unit, description, round(score, 6), convertible, tuple(reasons))


def _eligible(contract: str, variable: Mapping[str, Any]) -> bool:
    from cosim.plant.mapping import REAL_TYPES

    causality = CONTRACT[contract][0]
    if variable.get("type") not in REAL_TYPES or variable.get("causality") != causality:
        return False
    return causality != "parameter" or variable.get("variability") in ("fixed", "tunable")


def rank_candidates(variables: Sequence[Mapping[str, Any]], contract: str, *, outputs: Mapping[str, str] | None = None) -> list[Candidate]:
    """The variables that may carry ``contract``, best first.

    Parameters
    ----------
    variables
        Plain-data variables (name, type, causality, variability, unit, description), as
        :func:`cosim.plant.inspect.describe_fmu` lists them.
    contract
        A contract name (``docs/contract.md``).
    outputs
        State -> the output chosen for it, for ranking initial-state parameters by their link to it.
    """
    linked: list[str] = []
    if contract in INITIAL_STATES and outputs and contract[:-1] in outputs:
        linked = initial_names(outputs[contract[:-1]])
    ranked = [_score(contract, v, linked=linked) for v in variables if _eligible(contract, v) and v["name"] != contract]
    return sorted((c for c in ranked if c.score >= 1.0), key=lambda c: (-c.score, c.name))


def suggest_map(variables: Sequence[Mapping[str, Any]], *, mapped: Mapping[str, str] | None = None) -> dict[str, Candidate]:
    """The best variable for each contract signal the FMU does not carry under its own name.

    Signals whose contract name is a variable of the right causality (``mapped`` adds others,
    contract name -> FMU name) are left out, and their variables are not suggested for another.
    The outputs are chosen first, so that the initial-state parameters can be ranked by their
    link to them; each variable goes to one signal at most, the best-scoring pairs first.
    """
    taken = {str(v["name"]) for v in variables if str(v["name"]) in CONTRACT and _eligible(str(v["name"]), v)}
    present = dict.fromkeys(taken, "") | dict(mapped or {})
    taken |= set(present.values())

    def assign(contracts: Sequence[str], outputs: Mapping[str, str] | None = None) -> dict[str, Candidate]:
        pairs = [c for contract in contracts if contract not in present for c in rank_candidates(variables, contract, outputs=outputs)]
        chosen: dict[str, Candidate] = {}
        for candidate in sorted(pairs, key=lambda c: (-c.score, c.contract, c.name)):
            if candidate.score < THRESHOLD or not candidate.convertible:
                continue
            if candidate.contract in chosen or candidate.name in taken:
                continue
            chosen[candidate.contract] = candidate
            taken.add(candidate.name)
        return chosen

    others = [c for c in CONTRACT if c not in INITIAL_STATES]
    chosen = assign(others)
    outputs = {s: (present[s] or s) if s in present else chosen[s].name for s in STATES if s in present or s in chosen}
    chosen |= assign(INITIAL_STATES, outputs)
    return {c: chosen[c] for c in CONTRACT if c in chosen}
