//! `hrc task done GOAL`: tell the cell that a goal is done, as a foot pedal or a tablet would (JSON
//! on `hrc/{cell}/task/input`); intent turns it into the task event, which this waits to see.

use hrc_msgs::msg::{Side, TaskEvent, TaskEventMsg, TaskInputJson};
use hrc_msgs::{GoalId, HumanId, Keys};
use hrc_node::wire::decode;
use std::time::Duration;

#[derive(clap::Subcommand, Debug)]
pub enum Task {
    /// A goal is done: the person tied it (default) or the robot's part was done by other means.
    Done(DoneArgs),
}

#[derive(clap::Args, Debug)]
pub struct DoneArgs {
    goal: GoalId,
    /// Whose part is done.
    #[arg(long, value_enum, default_value = "human")]
    by: By,
    /// Which person (by default the one whose hand was last closest to the goal).
    #[arg(long)]
    human: Option<HumanId>,
    #[command(flatten)]
    bus: super::ClientArgs,
    /// How long to wait for the task event that confirms it, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum By {
    Human,
    Robot,
}

pub fn run(task: Task) -> anyhow::Result<()> {
    let Task::Done(args) = task;
    super::runtime()?.block_on(done(args))
}

async fn done(args: DoneArgs) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let session = super::bus_client(&args.bus, Some(args.timeout_ms)).await?;
    let keys = Keys::new(&args.bus.cell);
    let events = session
        .declare_subscriber(keys.task_events())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let input = TaskInputJson {
        goal: args.goal.clone(),
        done: match args.by {
            By::Human => Side::Human,
            By::Robot => Side::Robot,
        },
        human: args.human.clone(),
    };
    session
        .put(keys.task_input(), serde_json::to_vec(&input)?)
        .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
        .map_err(|e| anyhow::anyhow!("put on {}: {e}", keys.task_input()))?;
    let confirmed = tokio::time::timeout(Duration::from_millis(args.timeout_ms), async {
        while let Ok(sample) = events.recv_async().await {
            let Ok(env) = decode::<TaskEventMsg>(&sample) else {
                continue;
            };
            match env.body.event {
                TaskEvent::Tied { goal, human } if goal == args.goal => {
                    return Some(format!("{goal}: tied by {human}"));
                }
                TaskEvent::Stamped { goal } if goal == args.goal => {
                    return Some(format!("{goal}: stamped"));
                }
                _ => {}
            }
        }
        None
    })
    .await
    .ok()
    .flatten();
    let _ = session.close().await;
    match confirmed {
        Some(what) => {
            println!("{what} (confirmed by a task event)");
            Ok(())
        }
        None => anyhow::bail!(
            "sent, but no task event for {} within {} ms: is intent running with this goal in its \
             scene, is it done already, and may this user put on {}? (the router's `console` user may)",
            args.goal,
            args.timeout_ms,
            keys.task_input()
        ),
    }
}
