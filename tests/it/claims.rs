//! `.ci/claims.py`, which CI runs over docs/claims.toml: a claim that its table bears out holds, and
//! one it does not, or whose sentence is gone, fails with its reason.

use crate::support::{ROOT, tmp};
use std::process::Command;

#[test]
fn a_claim_holds_only_where_its_table_and_its_sentence_say_so() {
    let dir = tmp("claims");
    let doc = dir.join("doc.md");
    std::fs::write(
        &doc,
        "Hindsight is the fastest.\n\n<!-- from: hrc sim compare x.toml -->\n\
         | scene | robot s H / P / C | seeds hindsight clearest, least idle |\n|---|---|---|\n\
         | `x.toml` | 45.1 ± 0.1 / 48.6 ± 0.9 / 51.7 ± 1.1 | 0 (10 tied), 7 of 10 |\n",
    )
    .unwrap();
    let claims = dir.join("claims.toml");
    let claim = |says: &str, check: &str| {
        format!(
            "[[claim]]\nfile = {:?}\nsays = {says:?}\ntable = \"hrc sim compare x.toml\"\ncheck = {check:?}\n\n",
            doc.display().to_string()
        )
    };
    let run = |text: String| {
        std::fs::write(&claims, text).unwrap();
        Command::new("python3")
            .arg(format!("{ROOT}/.ci/claims.py"))
            .arg("--claims")
            .arg(&claims)
            .output()
            .unwrap()
    };
    let fastest = "below(row('x.toml')['robot s'].H, row('x.toml')['robot s'].C)";
    let good = run(claim("Hindsight is the fastest", fastest)
        + &claim(
            "Hindsight is the fastest",
            "row('x.toml')['seeds hindsight'].n[:2] == [0, 10]",
        ));
    assert!(good.status.success(), "{good:?}");
    assert!(String::from_utf8_lossy(&good.stdout).contains("2 of 2 claims hold"));
    let slower = "below(row('x.toml')['robot s'].C, row('x.toml')['robot s'].H)";
    let bad = run(
        claim("Hindsight is the fastest", slower) + &claim("Hindsight is the slowest", fastest)
    );
    assert!(!bad.status.success(), "{bad:?}");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("is false"), "{err}");
    assert!(
        err.contains("no longer says 'Hindsight is the slowest'"),
        "{err}"
    );
}
