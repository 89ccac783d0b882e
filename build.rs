//! Records the git revision the binary is built from (`ARREST_GIT_REVISION`, written into sweep
//! manifests), read from `.git` directly so that no `git` process runs and only a commit or a
//! checkout rebuilds.

use std::path::Path;

fn main() {
    let git = Path::new(".git");
    let mut revision = String::new();
    println!("cargo:rerun-if-changed=.git/HEAD");
    if let Ok(head) = std::fs::read_to_string(git.join("HEAD")) {
        let head = head.trim();
        if let Some(reference) = head.strip_prefix("ref: ") {
            println!("cargo:rerun-if-changed=.git/{reference}");
            println!("cargo:rerun-if-changed=.git/packed-refs");
            revision = std::fs::read_to_string(git.join(reference))
                .map(|s| s.trim().to_string())
                .ok()
                .or_else(|| {
                    let packed = std::fs::read_to_string(git.join("packed-refs")).ok()?;
                    packed.lines().find_map(|l| {
                        let (hash, name) = l.split_once(' ')?;
                        (name == reference).then(|| hash.to_string())
                    })
                })
                .unwrap_or_default();
        } else {
            revision = head.to_string();
        }
    }
    println!("cargo:rustc-env=ARREST_GIT_REVISION={revision}");
}
