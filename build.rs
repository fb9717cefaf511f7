// Records the git commit so every output can name the code that made it.
fn main() {
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output();
    if let Ok(o) = out {
        if o.status.success() {
            let v = String::from_utf8_lossy(&o.stdout).trim().to_string();
            println!("cargo:rustc-env=GRAINSPH_GIT={v}");
        }
    }
    // Where git keeps HEAD and the index: `.git/` in a clone, the worktree's own folder under
    // the main repository's `.git/worktrees/` in a linked worktree (where `.git` is a file, and
    // a missing path would rerun this script, and rebuild the crate, on every build).
    for f in ["HEAD", "index"] {
        let p = std::process::Command::new("git")
            .args(["rev-parse", "--git-path", f])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_else(|| format!(".git/{f}"));
        println!("cargo:rerun-if-changed={p}");
    }
}
