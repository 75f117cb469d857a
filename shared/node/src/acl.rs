//! A router's access control held to the dataflow table ([`hrc_msgs::dataflow`]): for each user,
//! what the ACL lets it put, answer and announce on the cell's keys (`hrc/...`), against what its
//! role's row names. A put the ACL refuses would be lost at the router; one it allows that no row
//! names is a way around the one path to the arm.

use hrc_msgs::dataflow::Role;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// What a user may send into the cell: `(message, key expression)` pairs of the ACL's ingress
/// allow rules on `hrc/` keys, per user name.
pub type Grants = BTreeMap<String, BTreeSet<(String, String)>>;

/// The messages whose grants the table decides. Reading (subscribing, querying, the liveliness
/// of others) is open to every user the router lets in, and is checked only for being there. A deny
/// is matched on its exact key expression: a wildcard deny (`hrc/**`) that takes a grant away is
/// not seen.
const WRITES: [&str; 5] = [
    "put",
    "delete",
    "declare_queryable",
    "reply",
    "liveliness_token",
];

/// Where an ACL and the table disagree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Mismatch {
    /// The ACL lets `user` send `message` on `key`, and no row says it does.
    Extra {
        user: String,
        message: String,
        key: String,
    },
    /// The row of `user` says it sends `message` on `key`, and the ACL refuses it.
    Missing {
        user: String,
        message: String,
        key: String,
    },
    /// A role the table has, with no user in the ACL.
    NoUser(Role),
    /// The ACL's JSON is not shaped as zenoh's access control.
    Shape(String),
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Mismatch::Extra { user, message, key } => write!(
                f,
                "the ACL lets {user} {message} on {key}, which its row of the dataflow table does not name"
            ),
            Mismatch::Missing { user, message, key } => write!(
                f,
                "{user}'s row of the dataflow table has it {message} on {key}, which the ACL refuses"
            ),
            Mismatch::NoUser(role) => write!(f, "no user {} in the ACL", role.user()),
            Mismatch::Shape(what) => write!(f, "the ACL is not zenoh's access control: {what}"),
        }
    }
}

fn strings(v: &Value, field: &str) -> Result<Vec<String>, Mismatch> {
    match v.get(field) {
        None => Ok(vec![]),
        Some(Value::Array(a)) => a
            .iter()
            .map(|s| {
                s.as_str()
                    .map(str::to_owned)
                    .ok_or_else(|| Mismatch::Shape(format!("{field} holds a non-string")))
            })
            .collect(),
        Some(_) => Err(Mismatch::Shape(format!("{field} is not a list"))),
    }
}

fn list<'a>(acl: &'a Value, field: &str) -> Result<&'a [Value], Mismatch> {
    acl.get(field)
        .and_then(Value::as_array)
        .map(Vec::as_slice)
        .ok_or_else(|| Mismatch::Shape(format!("no list {field}")))
}

/// What the ACL (`access_control`, as JSON) lets each user send into the cell, and whether each
/// may read: the users that may subscribe to `hrc/**`.
pub fn grants(acl: &Value) -> Result<(Grants, BTreeSet<String>), Mismatch> {
    // What this check reads is the whole of the ACL only when it is on and denies by default.
    if acl.get("enabled") != Some(&Value::Bool(true)) {
        return Err(Mismatch::Shape("access control is not enabled".into()));
    }
    if acl.get("default_permission").and_then(Value::as_str) != Some("deny") {
        return Err(Mismatch::Shape(
            "default_permission is not \"deny\": every key the rules leave out would be open"
                .into(),
        ));
    }
    let mut rules = BTreeMap::new();
    for r in list(acl, "rules")? {
        let id = r.get("id").and_then(Value::as_str).unwrap_or_default();
        rules.insert(id.to_owned(), r);
    }
    let mut subjects = BTreeMap::new();
    for s in list(acl, "subjects")? {
        let id = s.get("id").and_then(Value::as_str).unwrap_or_default();
        let users = strings(s, "usernames")?;
        // A subject of interfaces or certificates alone would match every user.
        if users.is_empty() {
            return Err(Mismatch::Shape(format!(
                "subject {id} names no usernames, so it would match every user"
            )));
        }
        subjects.insert(id.to_owned(), users);
    }
    // A deny wins over every allow, whatever the order (zenoh's rule); it is matched here on the
    // exact key expression.
    let (mut grants, mut denies, mut readers) = (Grants::new(), Grants::new(), BTreeSet::new());
    for p in list(acl, "policies")? {
        for subject in strings(p, "subjects")? {
            let users = subjects
                .get(&subject)
                .ok_or_else(|| Mismatch::Shape(format!("no subject {subject}")))?;
            for rule in strings(p, "rules")? {
                let r = rules
                    .get(&rule)
                    .ok_or_else(|| Mismatch::Shape(format!("no rule {rule}")))?;
                let allow = r.get("permission").and_then(Value::as_str) == Some("allow");
                // No flows: both, ingress included.
                let flows = strings(r, "flows")?;
                if !flows.is_empty() && !flows.iter().any(|f| f == "ingress") {
                    continue;
                }
                let (messages, keys) = (strings(r, "messages")?, strings(r, "key_exprs")?);
                for user in users {
                    let mine = if allow { &mut grants } else { &mut denies }
                        .entry(user.clone())
                        .or_default();
                    for m in &messages {
                        for k in keys.iter().filter(|k| k.starts_with("hrc/")) {
                            if m == "declare_subscriber" && k == "hrc/**" && allow {
                                readers.insert(user.clone());
                            }
                            if !WRITES.contains(&m.as_str()) {
                                continue;
                            }
                            mine.insert((m.clone(), k.clone()));
                        }
                    }
                }
            }
        }
    }
    for (user, denied) in denies {
        if let Some(mine) = grants.get_mut(&user) {
            mine.retain(|g| !denied.contains(g));
        }
    }
    Ok((grants, readers))
}

/// What a role's row says it sends: puts on its topics, a queryable and replies on what it
/// answers, and a service's own liveliness token.
pub fn expected(role: Role) -> BTreeSet<(String, String)> {
    let flow = role.flow();
    let mut out: BTreeSet<(String, String)> = flow
        .puts
        .iter()
        .map(|t| ("put".to_owned(), t.pattern().to_owned()))
        .collect();
    for t in flow.answers {
        out.insert(("declare_queryable".into(), t.pattern().into()));
        out.insert(("reply".into(), t.pattern().into()));
    }
    if let Some(s) = role.service() {
        out.insert(("liveliness_token".into(), format!("hrc/*/alive/{s}/*")));
    }
    out
}

/// Every way the ACL and the table disagree; empty when they agree. A user the table has no role
/// for (the ros2_control node) may send nothing on the cell's keys.
pub fn check(acl: &Value) -> Vec<Mismatch> {
    let (grants, readers) = match grants(acl) {
        Ok(g) => g,
        Err(e) => return vec![e],
    };
    let mut out = vec![];
    let mut diff = |user: &str, want: &BTreeSet<(String, String)>| {
        let have = grants.get(user).cloned().unwrap_or_default();
        for (message, key) in have.difference(want) {
            out.push(Mismatch::Extra {
                user: user.into(),
                message: message.clone(),
                key: key.clone(),
            });
        }
        for (message, key) in want.difference(&have) {
            out.push(Mismatch::Missing {
                user: user.into(),
                message: message.clone(),
                key: key.clone(),
            });
        }
    };
    for role in Role::ALL {
        diff(role.user(), &expected(role));
    }
    for user in grants.keys() {
        if !Role::ALL.iter().any(|r| r.user() == user) {
            diff(user, &BTreeSet::new());
        }
    }
    for role in Role::ALL {
        if !grants.contains_key(role.user()) {
            out.push(Mismatch::NoUser(role));
        } else if !readers.contains(role.user()) && !role.flow().takes.is_empty() {
            out.push(Mismatch::Missing {
                user: role.user().into(),
                message: "declare_subscriber".into(),
                key: "hrc/**".into(),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Value {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/zenoh/router.json5"
        );
        let config = zenoh::Config::from_file(path).expect("the shipped router configuration");
        let json = config
            .get_json("access_control")
            .expect("its access control");
        serde_json::from_str(&json).expect("as JSON")
    }

    /// The shipped router lets each user put exactly what its row of the table names.
    #[test]
    fn the_shipped_router_grants_what_the_dataflow_table_says() {
        let mismatches = check(&shipped());
        let text: Vec<String> = mismatches.iter().map(ToString::to_string).collect();
        assert!(mismatches.is_empty(), "{}", text.join("\n"));
    }

    /// The check can fail: an observer let to put hands, a console let to put the clock by a rule
    /// with no flows, the planner refused its commands, and a deny that takes the arm driver's
    /// state away are each found; an ACL open by default is refused whole.
    #[test]
    fn an_acl_that_strays_from_the_table_is_caught() {
        let mut acl = shipped();
        let rules = acl["rules"].as_array_mut().unwrap();
        rules.push(serde_json::json!({
            "id": "stray", "permission": "allow", "flows": ["ingress"],
            "messages": ["put"], "key_exprs": ["hrc/*/human/*/hand"],
        }));
        rules.push(serde_json::json!({
            "id": "no_state", "permission": "deny", "flows": ["ingress"],
            "messages": ["put"], "key_exprs": ["hrc/*/robot/*/state"],
        }));
        // A rule without flows is both ingress and egress: its grant is seen.
        rules.push(serde_json::json!({
            "id": "no_flows", "permission": "allow",
            "messages": ["put"], "key_exprs": ["hrc/*/clock"],
        }));
        let planner = rules.iter_mut().find(|r| r["id"] == "planner").unwrap();
        planner["key_exprs"] = serde_json::json!(["hrc/*/task/events"]);
        let policies = acl["policies"].as_array_mut().unwrap();
        policies.push(serde_json::json!({"rules": ["stray"], "subjects": ["observer"]}));
        policies.push(serde_json::json!({"rules": ["no_state"], "subjects": ["arm_driver"]}));
        policies.push(serde_json::json!({"rules": ["no_flows"], "subjects": ["console"]}));
        let found = check(&acl);
        let put = |user: &str, key: &str| (user.to_owned(), "put".to_owned(), key.to_owned());
        let mut extra = vec![];
        let mut missing = vec![];
        for m in &found {
            match m {
                Mismatch::Extra { user, message, key } => {
                    extra.push((user.clone(), message.clone(), key.clone()))
                }
                Mismatch::Missing { user, message, key } => {
                    missing.push((user.clone(), message.clone(), key.clone()))
                }
                other => panic!("{other}"),
            }
        }
        extra.sort();
        assert_eq!(
            extra,
            [
                put("console", "hrc/*/clock"),
                put("observer", "hrc/*/human/*/hand"),
            ]
        );
        // An ACL that is off, or open by default, is refused as a whole.
        let mut open = shipped();
        open["default_permission"] = serde_json::json!("allow");
        assert!(matches!(check(&open).as_slice(), [Mismatch::Shape(_)]));
        missing.sort();
        assert_eq!(
            missing,
            [
                put("arm-driver", "hrc/*/robot/*/state"),
                put("planner", "hrc/*/robot/*/cmd"),
            ]
        );
    }
}
