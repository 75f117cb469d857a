//! The counterbalanced schedule: a Williams design for the three algorithms.
//!
//! With an odd number of conditions one Latin square cannot balance carry-over, so the design is
//! two: the square `H P C / P C H / C H P` and its mirror `C P H / H C P / P H C`. Over any six
//! consecutive participants every algorithm comes first, second and third twice, and every
//! algorithm follows every other twice, so neither practice nor what came just before favours
//! one of them. Participants are best a multiple of six.

use hrc_core::policy::PolicyKind;

const H: PolicyKind = PolicyKind::Hindsight;
const P: PolicyKind = PolicyKind::PredictThenAct;
const C: PolicyKind = PolicyKind::Control;

/// The six orders, participant 1 taking the first.
pub const ORDERS: [[PolicyKind; 3]; 6] = [
    [H, P, C],
    [P, C, H],
    [C, H, P],
    [C, P, H],
    [H, C, P],
    [P, H, C],
];

/// The order of participant `n` (1-based, in the order they were registered).
pub fn order(n: usize) -> [PolicyKind; 3] {
    ORDERS[(n.max(1) - 1) % ORDERS.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_participants_balance_positions_and_carry_over() {
        for start in [1, 7, 13] {
            let orders: Vec<_> = (start..start + 6).map(order).collect();
            for k in PolicyKind::ALL {
                for pos in 0..3 {
                    assert_eq!(
                        orders.iter().filter(|o| o[pos] == k).count(),
                        2,
                        "{k} at {pos}"
                    );
                }
                for j in PolicyKind::ALL.into_iter().filter(|&j| j != k) {
                    let follows = orders
                        .iter()
                        .flat_map(|o| o.windows(2))
                        .filter(|w| w[0] == k && w[1] == j)
                        .count();
                    assert_eq!(follows, 2, "{j} after {k}");
                }
            }
        }
    }
}
