"""What the commands share: the env of a run, its optimum, the summary they print, plural words."""

from __future__ import annotations


def plural(count: int, word: str) -> str:
    """``1 collision``, ``2 collisions``, ``0 cycles``."""
    return f"{count} {word}{'' if count == 1 else 's'}"


def check_new_file(option: str, path, suffix: str, *, force: bool) -> None:
    """An error unless ``path`` (None: not asked for) ends in ``suffix`` and is new, or ``force`` is set."""
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise ValueError(f"{option} {path}: give a path ending in {suffix}")
    if path.is_dir():
        raise ValueError(f"{option} {path} is a folder: give a file path ending in {suffix}")
    if path.exists() and not force:
        raise ValueError(f"{option} {path} exists: pass --force to replace it, or give another path")


def make_env(case: int, reward_closer: float, max_cycles: int, observation: str, render_mode: str | None = None):
    """The AEC env of one of the report's cases with a run's env options."""
    from warehouse_env import env, paper_case

    return env(paper_case(case, reward_closer=reward_closer, max_cycles=max_cycles, observation=observation,
                          render_mode=render_mode))


def optimum(env) -> dict[str, float] | None:
    """Each robot's return in the exact optimal plan of the env's warehouse (None under lifelong tasks)."""
    from warehouse_env.planning import optimal_plan

    config = env.unwrapped.config
    return None if config.lifelong else optimal_plan(config).returns


def summary(rows: list[dict], window: int, best: dict[str, float] | None) -> str:
    """Per agent: mean return (and its share of the agent's optimum), moves, collisions, delivered.

    The means are over the last ``window`` episodes; ``best`` is each agent's
    return in the exact planner's optimal joint plan, or None for lifelong
    episodes (no one-shot optimum): then ``delivered`` counts deliveries and a
    last line gives the throughput, all robots' deliveries per cycle (every
    robot moves once a cycle, so an episode's cycles are its robots' moves).
    """
    import numpy as np

    agents = list(dict.fromkeys(r["agent"] for r in rows))
    last = max(r["episode"] for r in rows) if rows else -1
    window = max(1, min(window, last + 1))  # say the window used: a short run has fewer episodes
    lines = [f"means over the last {window} episodes (return, of optimum, moves, collisions, delivered):"]
    for agent in agents:
        mine = [r for r in rows if r["agent"] == agent and r["episode"] > last - window]
        ret, moves, collisions, delivered = (
            float(np.mean([float(r[m]) for r in mine])) for m in ("return", "moves", "collisions", "delivered"))
        share = "no optimum (lifelong)" if best is None else f"{ret / best[agent]:.0%} of {best[agent]:.2f}" \
            if ret >= 0 < best[agent] else f"< 0 (optimum {best[agent]:.2f})"
        lines.append(f"  {agent}: {ret:.2f}, {share}, {moves:.2f}, {collisions:.2f}, {delivered:.2f}")
    if last + 1 > window:
        per_episode = np.zeros(last + 1)
        for r in rows:
            per_episode[r["episode"]] += float(r["return"]) / len(agents)
        blocks = [per_episode[k:k + window].mean() for k in range(0, last + 1, window)]
        lines.append(f"mean return per agent, by blocks of {window} episodes: "
                     + ", ".join(f"{b:.2f}" for b in blocks))
    if best is None:
        recent = [r for r in rows if r["episode"] > last - window]
        episodes = sorted({r["episode"] for r in recent})
        rates = [sum(r["delivered"] for r in recent if r["episode"] == e)
                 / max(max(r["moves"] for r in recent if r["episode"] == e), 1) for e in episodes]
        lines.append(f"throughput (all robots' deliveries per cycle), mean over the last {window} episodes: "
                     f"{float(np.mean(rates)):.3f}")
    return "\n".join(lines)
