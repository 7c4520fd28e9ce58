//! What `load_policy` (the loader behind `pegrl eval`) says about files that are not a
//! policy: each message names the file and what is wrong with it as a policy, rather than
//! complaining about one particular format's fields.

use pegrl::store::load_policy;
use std::path::Path;

fn refusal(path: &Path) -> String {
    match load_policy(path) {
        Ok(_) => panic!("{} loaded as a policy", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn empty_files_are_named_and_called_empty() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("policy.qtable");
    std::fs::write(&empty, "").unwrap();
    let actor = dir.path().join("actor.txt");
    std::fs::write(&actor, "\n").unwrap();
    // What the file should have been is what its name says, not every format.
    for (path, want) in [
        (empty.as_path(), "the file is empty (0 bytes); expected a pegrl-qtable file"),
        (actor.as_path(), "the file is empty (1 bytes); expected a pegrl-ddpg-actor file"),
        (
            Path::new("/dev/null"),
            "the file is empty (0 bytes); expected a saved policy: a pegrl-qtable file",
        ),
    ] {
        let m = refusal(path);
        assert!(m.starts_with(&format!("{}: {want}", path.display())), "{m}");
    }
    let m = refusal(&empty);
    assert!(!m.contains("pegrl-ddpg-actor"), "a .qtable is not expected to be an actor: {m}");
}

#[test]
fn other_files_are_named_with_what_they_are_not() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("notes.txt", "hello\n", "not a pegrl-qtable or pegrl-ddpg-actor file: it is not JSON"),
        ("list.json", "[1, 2]\n", "not a JSON object"),
        ("other.json", "{\"a\": 1}\n", "it has no \"format\" field"),
        ("critic.txt", "{\"format\": \"pegrl-mlp\", \"version\": 3}\n", "field `format`"),
        ("old.qtable", "# pegrl Q-table v1\nstates 1\n", "the old `# pegrl Q-table` text format"),
        ("actor.txt", "pegrl-ddpg-actor 1\naction_low 1\n", "old `pegrl-ddpg-actor` text format"),
    ];
    for (name, text, want) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let m = refusal(&path);
        assert!(m.starts_with(&format!("{}: ", path.display())), "{m}");
        assert!(m.contains(want), "{name}: got `{m}`, want `{want}`");
    }
}
