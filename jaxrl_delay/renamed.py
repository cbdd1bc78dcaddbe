"""Old public names kept for one release: each use warns and names the new one."""

from __future__ import annotations

import warnings


def warn_renamed(old: str, new: str, why: str, category: type[Warning] = DeprecationWarning,
                 stacklevel: int = 3) -> None:
    """Warn that ``old`` is now ``new`` (``why``: the reason, in a few words) and goes next release."""
    warnings.warn(f"{old} is renamed {new} ({why}); {old} goes in the next release", category, stacklevel=stacklevel)


def module_getattr(module: str, namespace: dict, renamed: dict[str, str], why: str):
    """A module's ``__getattr__`` (PEP 562) that serves each old name of ``renamed`` as its new one
    from ``namespace`` (the module's ``globals()``), with :func:`warn_renamed`."""

    def __getattr__(name):
        if name in renamed:
            warn_renamed(f"{module}.{name}", f"{module}.{renamed[name]}", why)
            return namespace[renamed[name]]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


# Each old agent name -> the combination of config groups it stands for. `agent=<old>` in any
# composition is rewritten to it (upgrade_overrides); the groups it leaves out are observe=paper,
# residual=none, abstain=none. The results' agent label of a combination is its old name here
# (run.config.agent_label), so the results tables keep their labels.
AGENTS = {
    "paper": "agent=dqn methods=paper",
    "dqn": "agent=dqn methods=one_step",
    "nstep": "agent=dqn methods=n_step",
    "filtered": "agent=dqn methods=filtered",
    "delay_shifted": "agent=dqn methods=delay_shifted",
    "delay_curve": "agent=dqn methods=delay_curve",
    "shifted": "agent=dqn methods=shifted",
    "delay_aware": "agent=dqn methods=one_step observe=pending",
    "delay_aware_wide": "agent=dqn methods=one_step observe=pending agent.hidden=[120,84] agent.name=delay_aware_wide",
    "delay_predicted": "agent=dqn methods=one_step observe=predicted",
    "safe": "agent=dqn methods=one_step observe=predicted abstain=validated",
    "td3": "agent=td3 methods=one_step",
    "td3_predicted": "agent=td3 methods=one_step observe=predicted",
    "td3_safe": "agent=td3 methods=one_step observe=predicted abstain=validated",
    "td3_abstaining": "agent=td3 methods=one_step abstain=validated abstain.margins=[0.0,0.0001,0.001,0.01,0.1]",
    "td3_lqg_residual": "agent=td3 methods=one_step residual=lqg",
    "sac": "agent=sac methods=one_step",
    "sac_augmented": "agent=sac methods=one_step observe=pending",
    "sac_predicted": "agent=sac methods=one_step observe=predicted",
    "sac_safe": "agent=sac methods=one_step observe=predicted abstain=validated",
    "sac_residual": "agent=sac methods=one_step observe=predicted residual=lqr_tuned",
    "sac_residual_safe": "agent=sac methods=one_step observe=predicted residual=lqr_tuned abstain=validated",
    "sac_lqg_residual": "agent=sac methods=one_step residual=lqg",
    "sac_lqg_residual_safe": "agent=sac methods=one_step residual=lqg abstain=validated "
                             "abstain.margins=[0.0,0.0001,0.001,0.01,0.1] abstain.validation_intensities=[0.5,1.0,1.5]",
    "bpql": "agent=bpql methods=delay_shifted observe=pending",
}
LEARNERS = ("dqn", "td3", "sac", "bpql")  # old agent names that are learner names now: no warning
# Old config keys -> their names now (the value unchanged), and the keys that do nothing now.
KEYS = {
    "train.episodes": "train.slots", "train.chunk_episodes": "train.chunk_slots",
    "eval.every_episodes": "eval.every_slots", "agent.target_period_episodes": "agent.target_period_slots",
    "agent.learning_starts_episodes": "agent.learning_starts_slots",
    "agent.methods": "methods.names", "agent.observe": "observe", "agent.residual_on": "residual",
    "agent.abstain_margins": "abstain.margins", "agent.validation_motions": "abstain.validation_motions",
    "agent.validation_intensities": "abstain.validation_intensities",
}
IGNORED_KEYS = ("protocol", "paper_reference")
RESIDUAL_VALUES = {"null": "none", "causal_lqr": "lqr_tuned"}  # old agent.residual_on values -> residual's


def _split(override: str) -> tuple[str, str, str]:
    """``(prefix, key, value)`` of a command-line override: ``+agent.x=1`` -> ``("+", "agent.x", "1")``."""
    key, _, value = override.partition("=")
    prefix = key[: len(key) - len(key.lstrip("+~"))]
    return prefix, key[len(prefix):], value


def upgrade_overrides(overrides: list[str]) -> list[str]:
    """Overrides with every old name replaced by its new one, each with a FutureWarning: an old agent
    name by its combination (:data:`AGENTS`; a group the overrides also give keeps their choice), an
    old key by its new key (:data:`KEYS`), a dead key dropped. A sweep over old agent names
    (``agent=safe,td3``) is left as it is: the sweeper splits it, and each job's overrides are
    upgraded when its config is composed (:func:`upgrade_in_hydra`)."""
    given = {_split(o)[1] for o in overrides}
    out = []
    for override in overrides:
        prefix, key, value = _split(override)
        if key in IGNORED_KEYS:
            warnings.warn(f"{key} does nothing and is ignored ({override}); it goes in the next release",
                          FutureWarning, stacklevel=3)
        elif key in KEYS:
            value = RESIDUAL_VALUES.get(value, value) if key == "agent.residual_on" else value
            warn_renamed(key, KEYS[key], "it counts slots: episodes, or segments of a gymnax env" if "episodes" in key
                         else "each config group is its own node", FutureWarning, stacklevel=4)
            out.append(f"{prefix}{KEYS[key]}={value}")
        elif key == "agent" and not prefix and value in AGENTS:
            if value not in LEARNERS:
                warn_renamed(f"agent={value}", AGENTS[value], "the agent is chosen in config groups",
                             FutureWarning, stacklevel=4)
            combination = [o for o in AGENTS[value].split() if o.startswith("agent=") or _split(o)[1] not in given]
            out += combination
        else:
            out.append(override)
    return out


def upgrade_in_hydra() -> None:
    """Make every Hydra composition upgrade its overrides (:func:`upgrade_overrides`): the command
    line, each job of a sweep (``hydra.sweeper.params`` too, in whichever launcher composes it) and
    ``hydra.compose``. Hydra has no hook for rewriting overrides, so this wraps its config loader's
    ``load_configuration`` (where every composition passes); once only."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    load = ConfigLoaderImpl.load_configuration
    if getattr(load, "upgrades_overrides", False):
        return

    def load_configuration(self, config_name, overrides, *args, **kwargs):
        return load(self, config_name, upgrade_overrides(list(overrides)), *args, **kwargs)

    load_configuration.upgrades_overrides = True
    ConfigLoaderImpl.load_configuration = load_configuration
