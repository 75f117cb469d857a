//! `hrc estop`: engage an arm's e-stop (latched), or reset it, from any host that reaches the bus;
//! then wait for the arm's state to confirm it.

use hrc_msgs::msg::{ArmMode, EStopAction, EStopMsg, RobotState};
use hrc_msgs::{ArmId, Keys};
use hrc_node::wire::{Publisher, Qos, decode};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Release a latched e-stop instead of engaging one.
    #[arg(long)]
    reset: bool,
    /// Why (shown in the arm's state and logs).
    #[arg(long, default_value = "hrc estop")]
    reason: String,
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    #[command(flatten)]
    bus: super::ClientArgs,
    /// How long to wait for the arm to confirm, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    super::runtime()?.block_on(estop(args))
}

async fn estop(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let session = super::bus_client(&args.bus, Some(args.timeout_ms)).await?;
    let keys = Keys::new(&args.bus.cell);
    let states = session
        .declare_subscriber(keys.robot_state(&args.arm))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut publisher: Publisher<EStopMsg> =
        Publisher::declare(&session, keys.estop(&args.arm), Qos::Safety).await?;
    let action = if args.reset {
        EStopAction::Reset
    } else {
        EStopAction::Engage
    };
    let sent = Instant::now();
    publisher
        .put(
            hrc_node::clock::unix_now(),
            EStopMsg {
                action,
                reason: args.reason.clone(),
            },
        )
        .await?;
    let limit = Duration::from_millis(args.timeout_ms);
    let confirmed = tokio::time::timeout(limit, async {
        while let Ok(sample) = states.recv_async().await {
            let Ok(env) = decode::<RobotState>(&sample) else {
                continue;
            };
            let latched = env.body.mode == ArmMode::EStop;
            if latched != args.reset {
                return Some(env.body);
            }
        }
        None
    })
    .await
    .ok()
    .flatten();
    let _ = session.close().await;
    match confirmed {
        Some(st) => {
            println!(
                "{}: {} (confirmed by the arm's state in {:.0} ms: mode {:?}{})",
                args.arm,
                if args.reset {
                    "e-stop released"
                } else {
                    "E-STOP ENGAGED"
                },
                sent.elapsed().as_secs_f64() * 1e3,
                st.mode,
                st.fault.map(|f| format!(", {f}")).unwrap_or_default()
            );
            Ok(())
        }
        None => anyhow::bail!(
            "sent, but the arm {} did not confirm within {} ms: is its driver running, and may this client put on {}?",
            args.arm,
            args.timeout_ms,
            keys.estop(&args.arm)
        ),
    }
}
