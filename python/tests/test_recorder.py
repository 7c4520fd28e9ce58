"""RunRecorder writes the CLI's run folder, which `pegrl compare` reads."""

import csv
import subprocess
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

import pegrl

SHORT = {"task": {"max_steps": 6}}


def record(out, seed=4, episodes=3, label="SAC (Stable-Baselines3)"):
    env = pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), out, label=label)
    totals = []
    for k in range(episodes):
        env.reset(seed=seed if k == 0 else None)
        total, done = 0.0, False
        while not done:
            _, r, te, tr, info = env.step([1.0, 2.0, 3.0])
            total += r
            done = te or tr
        totals.append(total)
    folder = env.folder
    env.close()
    return folder, totals


def test_run_folder_layout(tmp_path):
    folder, totals = record(tmp_path)
    assert folder == tmp_path / "ddpg" / "seed-4"
    assert sorted(p.name for p in folder.iterdir()) == ["DONE", "config.toml", "episodes.csv", "method.toml"]
    with open(folder / "episodes.csv") as f:
        assert f.readline().strip() == "episode,reward,steps,depth_mm,success,max_force_n,outcome"
    with open(folder / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["reward"]) for r in rows] == totals
    assert all(r["success"] in ("true", "false") for r in rows)
    config = tomllib.loads((folder / "config.toml").read_text())
    assert config["run"] == {"experiment": "ddpg", "episodes": 3, "seed": 4}
    assert config["task"]["max_steps"] == 6
    assert tomllib.loads((folder / "method.toml").read_text())["label"] == "SAC (Stable-Baselines3)"


def test_pegrl_compare_reads_it(pegrl_cli, tmp_path):
    record(tmp_path, seed=1)
    record(tmp_path, seed=2)
    result = subprocess.run([pegrl_cli, "compare", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "DDPG" in result.stdout or "ddpg" in result.stdout.lower()


def test_no_done_without_episodes(tmp_path):
    env = pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), tmp_path)
    env.reset(seed=0)
    env.step([1.0, 1.0, 1.0])
    folder = env.folder
    env.close()
    assert not (folder / "DONE").exists()
