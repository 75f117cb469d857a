//! `hrc belief`: the current belief of a person (or everyone), from any machine that can reach the bus.

use hrc_msgs::msg::BeliefMsg;
use hrc_msgs::{HumanId, Keys};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    bus: super::ClientArgs,
    /// Whose belief; everyone's if absent.
    #[arg(long)]
    human: Option<HumanId>,
    /// Print the service's JSON as it comes (one object per line).
    #[arg(long)]
    json: bool,
    /// How long to wait for the router, and then for answers, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let runtime = super::runtime()?;
    runtime.block_on(query(args))
}

async fn query(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let session = super::bus_client(&args.bus, Some(args.timeout_ms)).await?;
    let keys = Keys::new(&args.bus.cell);
    let key = args
        .human
        .as_ref()
        .map_or_else(|| keys.beliefs(), |h| keys.belief(h));
    let selector = if args.json {
        format!("{key}?format=json")
    } else {
        key
    };
    let replies = session
        .get(&selector)
        .timeout(Duration::from_millis(args.timeout_ms))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut answered = 0;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) if args.json => {
                println!(
                    "{}",
                    sample
                        .payload()
                        .try_to_string()
                        .map_err(|e| anyhow::anyhow!("{e}"))?
                );
                answered += 1;
            }
            Ok(sample) => {
                let env = hrc_msgs::decode::<BeliefMsg>(&sample.payload().to_bytes())?;
                let b = &env.body;
                let goals: Vec<String> = b
                    .goals
                    .iter()
                    .map(|g| format!("{} {:.3}", g.goal, g.p))
                    .collect();
                println!(
                    "{} at {:.2} s (hand sample {}): {}",
                    b.human,
                    env.stamp,
                    b.hand_seq,
                    goals.join(", ")
                );
                answered += 1;
            }
            Err(e) => anyhow::bail!(
                "intent refused the query: {}",
                e.payload().try_to_string().unwrap_or_default()
            ),
        }
    }
    anyhow::ensure!(
        answered > 0,
        "no belief for {selector}: is intent running on cell {} and has it seen a hand?",
        args.bus.cell
    );
    Ok(())
}
