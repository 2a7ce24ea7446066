"""The configuration of one training run: ``TrainConfig``, its identity and its construction.

``make_config(**flat_fields)`` builds a ``TrainConfig`` the way the command line does
(defaults < ``preset="paper"`` < explicit fields); ``run_id_of`` names the run by a hash of
every field that changes its numbers; ``config_from_json`` rebuilds a config from the
store's ``config_json``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from pathlib import Path
from typing import Optional

from lab import validation as v
from .agents import AGENTS, DEEP_AGENTS, DeepAgent, agent_row
from .dynamics import DynamicsConfig
from .envs import ENVS, engine_power, sparse_threshold
from .explore import ExploreConfig
from .langevin import LangevinConfig
from .mbpo import MBPOConfig
from .pomp import POMPConfig
from .hyperparameters import PRESETS
from .sac import SACConfig
from .termination import termination_fn
from .thompson import ThompsonConfig

__all__ = ["AGENTS", "SUB_CONFIGS", "TrainConfig", "make_config", "config_from_json", "run_id_of",
           "checkpoint_path", "jsonable", "paper_preset", "fields_read", "read_by"]

SUB_CONFIGS = (("sac", SACConfig), ("langevin", LangevinConfig), ("thompson", ThompsonConfig),
               ("mbpo", MBPOConfig), ("dynamics", DynamicsConfig), ("pomp", POMPConfig),
               ("explore", ExploreConfig))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
      agent: "sac", "pets-sac", "mbpo", "pets-mbpo", "pomp", "pets-pomp", "eps-sac" (SAC
        with a uniform random action with probability ε_t of ``thompson``), or one of the
        temporally correlated arms of ``pets.explore``: "sac-ou", "eps-sac-hold",
        "pets-sac-episode". An agent refuses a sub-config setting it does not read
        (``fields_read``), in one line.
      env: an environment of ``pets.envs.ENVS`` (e.g. Hopper-v5).
      sparse_threshold: the sparse reward's threshold of a sparse-reward env
        (``pets.envs``; None: the env's default).
      steps: environment steps to train for (integer > learning_starts).
      seed: root seed of the run's SeedSequence (integer >= 0).
      learning_starts: uniformly random steps before the first update (integer >= 1).
      buffer_size: replay capacity (integer >= learning_starts).
      eval_every: steps between deterministic evaluations (integer >= 0; 0: only the final
        one, which always runs at the last step).
      eval_episodes: episodes per evaluation (integer >= 1).
      log_every: steps between rows of training metrics (integer >= 1).
      checkpoint_every: steps between checkpoints (integer >= 0; 0: none).
      checkpoint_dir: directory of the checkpoints.
      store: path of the SQLite results store.
      tensorboard: directory for TensorBoard event files, or None (needs tensorboardX).
      progress: show a progress bar.
      preset: None or "paper" (recorded; ``make_config`` applies it).
      sac: SACConfig.
      langevin: LangevinConfig (pets-sac, pets-mbpo and pets-pomp only).
      thompson: ThompsonConfig (pets-sac, pets-mbpo and pets-pomp; eps-sac reads its ε).
      mbpo: MBPOConfig (mbpo, pets-mbpo, pomp and pets-pomp only).
      dynamics: DynamicsConfig (mbpo, pets-mbpo, pomp and pets-pomp only).
      pomp: POMPConfig (pomp and pets-pomp only).
      explore: ExploreConfig (sac-ou's OU noise, eps-sac-hold's hold; ``pets.explore``).
      power: MountainCarContinuous-v0's engine power in (0, 0.003] (``pets.envs``; None:
        the standard 0.0015; lower is harder).
    """

    agent: str = "sac"
    env: str = "Hopper-v5"
    steps: int = 100_000
    seed: int = 0
    learning_starts: int = 5000
    buffer_size: int = 1_000_000
    eval_every: int = 5000
    eval_episodes: int = 10
    log_every: int = 1000
    checkpoint_every: int = 0
    checkpoint_dir: str = "results/checkpoints"
    store: str = "results/lmclsvi.sqlite"
    tensorboard: Optional[str] = None
    progress: bool = True
    preset: Optional[str] = None
    sac: SACConfig = SACConfig()
    langevin: LangevinConfig = LangevinConfig()
    thompson: ThompsonConfig = ThompsonConfig()
    mbpo: MBPOConfig = MBPOConfig()
    dynamics: DynamicsConfig = DynamicsConfig()
    pomp: POMPConfig = POMPConfig()
    sparse_threshold: Optional[float] = None
    explore: ExploreConfig = ExploreConfig()
    power: Optional[float] = None

    @property
    def kind(self) -> DeepAgent:
        """The agent's row of the deep-agent table (``pets.agents.DEEP_AGENTS``)."""
        return DEEP_AGENTS[self.agent]

    def __post_init__(self):
        c = "TrainConfig"
        v.choice(c, "agent", self.agent, tuple(DEEP_AGENTS))
        v.choice(c, "env", self.env, tuple(ENVS))
        sparse_threshold(self.env, self.sparse_threshold)
        engine_power(self.env, self.power)
        if self.kind.model_round:  # model rollouts must stop where the env would
            try:
                termination_fn(self.env)
            except ValueError:
                raise v.ConfigError(f"{c}.agent {self.agent} rolls out a model and needs the "
                                    f"env's termination rule, which {self.env} lacks "
                                    f"(pets.termination); model-free agents: "
                                    f"{', '.join(_model_free())}") from None
        v.integer(c, "steps", self.steps, 1)
        v.integer(c, "seed", self.seed, 0)
        v.integer(c, "learning_starts", self.learning_starts, 1)
        v.integer(c, "buffer_size", self.buffer_size, 1)
        v.integer(c, "eval_every", self.eval_every, 0)
        v.integer(c, "eval_episodes", self.eval_episodes, 1)
        v.integer(c, "log_every", self.log_every, 1)
        v.integer(c, "checkpoint_every", self.checkpoint_every, 0)
        # Nothing would be trained: refuse before any work (the run would store an
        # untrained policy as finished).
        if self.steps <= self.learning_starts:
            raise v.ConfigError(f"{c}.steps must be > learning_starts={self.learning_starts} "
                                f"(no update happens before it), got {self.steps!r}")
        if self.buffer_size < self.learning_starts:
            raise v.ConfigError(f"{c}.buffer_size must be >= learning_starts="
                                f"{self.learning_starts} (the buffer could never reach the "
                                f"learning start), got {self.buffer_size!r}")
        if self.preset is not None:
            v.choice(c, "preset", self.preset, PRESETS)


def _model_free() -> tuple[str, ...]:
    return tuple(name for name, kind in DEEP_AGENTS.items() if not kind.model_round)


def paper_preset(agent: str, env: str) -> tuple[dict, dict]:
    """The paper's values for ``agent`` on ``env`` (its row's ``paper``, ``pets.hyperparameters``):
    (overrides {field: value}, sources {field: "table / default"}).

    Raises:
      ConfigError: an unknown agent, or one whose row has no paper values (one line).
      ValueError: the paper has no values for this agent on ``env``.
    """
    row = agent_row(agent)
    if row.paper is None:
        raise v.ConfigError(f"TrainConfig.preset 'paper' has no values for agent {agent} "
                            f"(its row of pets.agents.DEEP_AGENTS names none); set the "
                            f"hyperparameters without --preset")
    return row.paper(env)


# Fields that do not change a run's numbers: they are left out of its identity, so a run
# can be resumed with a longer budget, another store or without a progress bar.
_PLUMBING = ("steps", "eval_every", "eval_episodes", "log_every", "checkpoint_every",
             "checkpoint_dir", "store", "tensorboard", "progress")


def jsonable(config: TrainConfig) -> dict:
    """The config as plain JSON types (what the store's ``config_json`` holds)."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=str))


def config_from_json(d: dict) -> TrainConfig:
    """Inverse of the store's ``config_json`` (lists back to tuples)."""
    tup = lambda x: tuple(x) if isinstance(x, list) else x  # noqa: E731
    # A sub-config a stored run predates (e.g. mbpo for a SAC run) takes its defaults.
    subs = {name: cls(**{k: tup(val) for k, val in d.get(name, {}).items()})
            for name, cls in SUB_CONFIGS}
    return TrainConfig(**{**{k: val for k, val in d.items() if k not in subs}, **subs})


def _declared(hint, value):
    """``value`` in its field's declared type where two spellings are one value: an int given
    for a float field (a TOML ``-1`` for ``-1.0``) is that float, in a tuple of floats too."""
    args = typing.get_args(hint)
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and (hint is float or float in args):
        return float(value)
    if isinstance(value, tuple) and typing.get_origin(hint) is tuple and args[:1] == (float,):
        return tuple(float(x) if isinstance(x, int) and not isinstance(x, bool) else x
                     for x in value)
    return value


def _canonical(config) -> dict:
    """``jsonable(config)`` with one spelling per value (``_declared``), sub-configs too."""
    hints = typing.get_type_hints(type(config))
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = (_canonical(value) if dataclasses.is_dataclass(value)
                       else _declared(hints[f.name], value))
    return json.loads(json.dumps(out, default=str))


def run_id_of(config: TrainConfig) -> str:
    """``agent-env-sSEED-HASH``: HASH covers every field that changes the run's numbers, each
    value in one spelling (``-1`` and ``-1.0`` are one setting). ``preset`` is not one of
    them: the values it set are in the fields, so a paper-preset run and the same values given
    explicitly are one run (its hash is taken as if preset were unset, which keeps every id
    of a run without a preset as it was)."""
    d = {k: val for k, val in _canonical(config).items() if k not in _PLUMBING}
    d["preset"] = None
    kind = config.kind
    for name, _ in SUB_CONFIGS:  # settings the agent never reads do not change its numbers
        if name not in kind.configs:
            d.pop(name)
    if kind.thompson_fields is not None:  # e.g. ε-uniform reads ε alone
        d["thompson"] = {k: d["thompson"][k] for k in kind.thompson_fields}
    if kind.explore_fields is not None and "explore" in d:
        d["explore"] = {k: d["explore"][k] for k in kind.explore_fields}
    for name in ("sparse_threshold", "power"):  # the env's default: ids from before stay
        if d[name] is None:
            d.pop(name)
    if d.get("mbpo", {}).get("rollout_dynamics") == "model":   # likewise MBPO's own rollouts
        d["mbpo"].pop("rollout_dynamics")
    digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:10]
    return f"{config.agent}-{config.env}-s{config.seed}-{digest}"


def checkpoint_path(config: TrainConfig) -> Path:
    """Where the run's (single, overwritten) checkpoint lives."""
    return Path(config.checkpoint_dir) / f"{run_id_of(config)}.pkl"


def make_config(**fields) -> TrainConfig:
    """A TrainConfig from flat field names (as the CLI gives them).

    Precedence: each config's defaults < the preset (``preset="paper"``) < explicit fields.
    Unknown names raise ConfigError.
    """
    fields = dict(fields)
    agent = fields.get("agent", TrainConfig.agent)
    env = fields.get("env", TrainConfig.env)
    top_names = {f.name for f in dataclasses.fields(TrainConfig)} - {n for n, _ in SUB_CONFIGS}
    sub_fields = {name: {f.name for f in dataclasses.fields(cls)} for name, cls in SUB_CONFIGS}
    known = top_names.union(*sub_fields.values())
    unknown = sorted(set(fields) - known)
    if unknown:
        raise v.ConfigError(f"unknown hyperparameter {unknown[0]!r}")
    _refuse_unread(agent, fields)
    merged = {}
    if fields.get("preset") == "paper":
        if env not in ENVS:
            v.choice("TrainConfig", "env", env, tuple(ENVS))
        try:
            merged.update(paper_preset(agent, env)[0])
        except v.ConfigError:      # an unknown agent, or one without paper values
            raise
        except ValueError as err:  # the paper has no row for this agent on this env
            raise v.ConfigError(f"TrainConfig.preset 'paper' has no values for agent {agent} "
                                f"on {env} ({err}); set the hyperparameters without "
                                f"--preset") from None
    merged.update(fields)
    top = {k: val for k, val in merged.items() if k in top_names}
    for name, cls in SUB_CONFIGS:
        top[name] = cls(**{k: val for k, val in merged.items() if k in sub_fields[name]})
    return TrainConfig(**top)


def fields_read(agent: str) -> dict[str, tuple[str, ...]]:
    """The sub-config fields ``agent`` reads, by sub-config (its row's ``configs``, cut to
    ``thompson_fields`` / ``explore_fields``); every ``TrainConfig`` field is read by all."""
    kind = agent_row(agent)
    out = {}
    for name, cls in SUB_CONFIGS:
        if name not in kind.configs:
            continue
        names = tuple(f.name for f in dataclasses.fields(cls))
        only = {"thompson": kind.thompson_fields, "explore": kind.explore_fields}.get(name)
        out[name] = names if only is None else tuple(only)
    return out


def read_by(agent: str, fields: dict) -> dict:
    """The flat ``fields`` that ``agent`` reads: shared defaults (a sweep's top level and
    studies, a test's sizes) cut to one agent; top-level and unknown names are kept (for
    ``make_config`` to judge), as is everything for an unknown agent."""
    if agent not in DEEP_AGENTS:
        return dict(fields)
    read = {f for names in fields_read(agent).values() for f in names}
    sub = {f.name for _, cls in SUB_CONFIGS for f in dataclasses.fields(cls)}
    return {k: val for k, val in fields.items() if k not in sub or k in read}


def _refuse_unread(agent: str, fields: dict) -> None:
    """A setting the agent does not read: one line naming it and what the agent reads."""
    if agent not in DEEP_AGENTS:
        return                      # TrainConfig names the agents
    read = {f for names in fields_read(agent).values() for f in names}
    owner = {f.name: name for name, cls in SUB_CONFIGS for f in dataclasses.fields(cls)}
    unread = sorted(f for f in fields if f in owner and f not in read)
    if unread:
        mine = fields_read(agent)
        extra = "; ".join(f"{n}: {', '.join(fs)}" for n, fs in mine.items() if n != "sac")
        raise v.ConfigError(
            f"TrainConfig.agent {agent} does not read {unread[0]} ({owner[unread[0]]}); "
            f"it reads every sac field" + (f" and {extra}" if extra else ""))
