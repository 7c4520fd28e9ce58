"""RunRecorder writes the CLI's run folder, which `pegrl compare` reads."""

import csv
import hashlib
import subprocess
from pathlib import Path

import pytest
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

import pegrl

SHORT = {"task": {"max_steps": 6}}


def record(out, seed=4, episodes=3, label="SAC (Stable-Baselines3)", **kwargs):
    env = pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), out, label=label, **kwargs)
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


# --- Issue 22: a recorder's folder gets pegrl's manifest and its write-once rules. ---

ROOT = Path(__file__).resolve().parents[2]
RECORDED = ["config.toml", "episodes.csv", "method.toml"]


def snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_done_is_the_manifest_of_its_files(tmp_path):
    folder, _ = record(tmp_path)
    done = tomllib.loads((folder / "DONE").read_text())
    crate = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    assert (done["format"], done["version"], done["kind"], done["pegrl"]) == ("pegrl-manifest", 1, "run", crate)
    assert set(done["depends"]) == {"arch", "os", "target_env", "compiled_features", "cpu_features"}
    assert [f["path"] for f in done["files"]] == RECORDED
    for f in done["files"]:
        data = (folder / f["path"]).read_bytes()
        assert (f["bytes"], f["sha256"]) == (len(data), hashlib.sha256(data).hexdigest()), f["path"]
    # Without a label there is no method.toml, and the manifest lists what is there.
    folder, _ = record(tmp_path / "unlabelled", label=None)
    assert [f["path"] for f in tomllib.loads((folder / "DONE").read_text())["files"]] == ["config.toml", "episodes.csv"]


def test_compare_names_the_label_and_refuses_an_edited_folder(pegrl_cli, tmp_path):
    record(tmp_path, seed=1)
    folder, _ = record(tmp_path, seed=2)
    result = subprocess.run([pegrl_cli, "compare", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "SAC (Stable-Baselines3)" in result.stdout, result.stdout
    # The audit's edit: an episode turned into a success after the folder finished.
    episodes = folder / "episodes.csv"
    lines = episodes.read_text().splitlines()
    cells = lines[1].split(",")
    cells[4], cells[6] = "true", "success"
    lines[1] = ",".join(cells)
    episodes.write_text("\n".join(lines) + "\n")
    result = subprocess.run([pegrl_cli, "compare", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode != 0, result.stdout
    assert str(folder) in result.stderr and "fails its manifest" in result.stderr, result.stderr
    assert "episodes.csv" in result.stderr, result.stderr


def test_a_finished_run_is_refused_unless_replaced(tmp_path):
    folder, _ = record(tmp_path, seed=4)
    before = snapshot(folder)
    with pytest.raises(pegrl.RunFolderRefused) as refused:
        record(tmp_path, seed=4, label="TD3 (Stable-Baselines3)")
    message = str(refused.value)
    assert isinstance(refused.value, FileExistsError)
    assert str(folder) in message and "finished" in message, message
    assert all(name in message for name in ["DONE", *RECORDED]), message
    assert "replace=True" in message, message
    assert snapshot(folder) == before, "a refused recorder leaves the folder untouched"
    record(tmp_path, seed=4, episodes=1, label="TD3 (Stable-Baselines3)", replace=True)
    assert tomllib.loads((folder / "method.toml").read_text())["label"] == "TD3 (Stable-Baselines3)"
    assert [f["path"] for f in tomllib.loads((folder / "DONE").read_text())["files"]] == RECORDED


def test_an_unfinished_run_of_pegrl_is_refused_and_replace_removes_only_pegrl_files(tmp_path):
    folder = tmp_path / "ddpg" / "seed-4"
    (folder / "eval").mkdir(parents=True)
    for name in ["episodes.csv", "steps.csv", "actor.txt", "eval/episodes.csv"]:
        (folder / name).write_text("an interrupted pegrl run\n")
    before = snapshot(folder)
    with pytest.raises(pegrl.RunFolderRefused) as refused:
        record(tmp_path, seed=4)
    message = str(refused.value)
    assert str(folder) in message and "unfinished" in message and "actor.txt" in message, message
    assert snapshot(folder) == before
    record(tmp_path, seed=4, episodes=1, label=None, replace=True)
    assert sorted(snapshot(folder)) == ["DONE", "config.toml", "episodes.csv"], "the old run's files and eval/ are gone"


def test_foreign_files_are_refused_and_kept_even_with_replace(tmp_path):
    folder = tmp_path / "ddpg" / "seed-4"
    folder.mkdir(parents=True)
    # qtable.json and actor.json: names pegrl never writes (the recorder used to delete them).
    for name in ["qtable.json", "actor.json", "notes.txt"]:
        (folder / name).write_text("mine\n")
    (folder / "DONE").write_text("")
    before = snapshot(folder)
    for replace in (False, True):
        env = pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), tmp_path, replace=replace)
        with pytest.raises(pegrl.RunFolderRefused) as refused:
            env.reset(seed=4)
        message = str(refused.value)
        assert str(folder) in message and all(n in message for n in ["qtable.json", "actor.json", "notes.txt"]), message
        assert snapshot(folder) == before, f"replace={replace}: nothing removed"
    with pytest.raises(TypeError, match="replace"):
        pegrl.RunRecorder(pegrl.PegInHoleEnv("ddpg", SHORT), tmp_path, replace="yes")  # type: ignore[arg-type]
