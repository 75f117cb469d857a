//! `hrc credentials`: make the cell's credentials for the shipped router configuration
//! (`deploy/zenoh/router.json5`): a random password per user and the router's dictionary.

use hrc_node::credentials::{DICTIONARY, USERS, password_file, write};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where to write them (git ignores the default). Passwords already there are kept; delete the
    /// folder to make new ones.
    #[arg(long, default_value = "deploy/secrets")]
    dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    write(&args.dir)
        .map_err(|e| anyhow::anyhow!("cannot write credentials in {}: {e}", args.dir.display()))?;
    println!(
        "the router's dictionary: {}",
        args.dir.join(DICTIONARY).display()
    );
    for user in USERS {
        println!(
            "{user:<11} --user {user} --password-file {}",
            password_file(&args.dir, user).display()
        );
    }
    Ok(())
}
