//! Request streams that batch: the operations a fleet stream sends (subscribe, command,
//! ...) are queued as they come and each message takes whatever is queued when HTTP/2 can
//! send, so messages grow with load and a lone operation is never delayed.
//!
//! A message applies its operations field by field (all subscriptions, then all
//! commands, ...), so a message may only hold operations whose [`Ranked::rank`] (their
//! field's position) does not decrease: an operation ranked before the previous one starts
//! the next message, and operations are applied in the order they were queued.
//!
//! The serving side batches too: [`run_outbound`] sends whatever the subscribed robots
//! have ready as one message.

use std::collections::VecDeque;

use futures::stream::{BoxStream, SelectAll};
use futures::{FutureExt, Stream, StreamExt};
use tokio::sync::mpsc;

/// An operation placed in a message field.
pub trait Ranked {
    /// The position of the operation's field in its message (applied in this order).
    fn rank(&self) -> u8;
}

/// The operations of the next message: queued ones in order, at most `max`, while their
/// rank does not decrease.
pub fn next_batch<T: Ranked>(pending: &mut VecDeque<T>, max: usize) -> Vec<T> {
    let mut batch = Vec::new();
    let mut rank = 0;
    while let Some(op) = pending.front() {
        if op.rank() < rank || batch.len() == max {
            break;
        }
        rank = op.rank();
        batch.extend(pending.pop_front());
    }
    batch
}

/// The request stream of `queue`: each item is `build` of one [`next_batch`] of at most
/// `max` operations. Ends when every sender is gone and the queue is drained.
pub fn requests<T, R>(
    queue: mpsc::UnboundedReceiver<T>,
    max: usize,
    build: fn(Vec<T>) -> R,
) -> impl Stream<Item = R>
where
    T: Ranked + Send,
{
    futures::stream::unfold(
        (queue, VecDeque::new()),
        move |(mut queue, mut pending)| async move {
            if pending.is_empty() {
                let mut received = Vec::new();
                if queue.recv_many(&mut received, max).await == 0 {
                    return None;
                }
                pending.extend(received);
            }
            // Whatever else is queued now joins (no waiting).
            while pending.len() < max {
                match queue.try_recv() {
                    Ok(op) => pending.push_back(op),
                    Err(_) => break,
                }
            }
            let batch = next_batch(&mut pending, max);
            Some((build(batch), (queue, pending)))
        },
    )
}

/// The outbound side of a fleet stream (a server's responses): the inbound task sends
/// orders (subscribe a robot, unsubscribe it, report a refusal), the subscribed robots'
/// streams are merged (polled only when they wake), and each response message carries
/// whatever is ready, at most `max` items.
pub trait Outbound {
    /// What the inbound task tells the outbound one.
    type Order;
    /// What one subscribed robot's stream yields.
    type Event;
    /// One entry of a response message.
    type Item;
    /// Applies an order: may push a robot's stream into `merged` and items into `batch`.
    fn order(
        &mut self,
        order: Self::Order,
        merged: &mut SelectAll<BoxStream<'static, Self::Event>>,
        batch: &mut Vec<Self::Item>,
    );
    /// Turns an event into items of the message being built.
    fn event(&mut self, event: Self::Event, batch: &mut Vec<Self::Item>);
}

/// Runs `outbound` until the client goes, `stop` resolves, or the inbound task has ended
/// and no robot is left: `build` makes each response message of a batch.
pub async fn run_outbound<O: Outbound, M>(
    mut outbound: O,
    mut orders: mpsc::UnboundedReceiver<O::Order>,
    tx: mpsc::Sender<Result<M, tonic::Status>>,
    max: usize,
    build: fn(Vec<O::Item>) -> M,
    stop: impl Future<Output = ()>,
) {
    let mut merged: SelectAll<BoxStream<'static, O::Event>> = SelectAll::new();
    let mut batch = Vec::new();
    let mut orders_open = true;
    tokio::pin!(stop);
    loop {
        tokio::select! {
            order = orders.recv(), if orders_open => match order {
                Some(order) => outbound.order(order, &mut merged, &mut batch),
                None => orders_open = false,
            },
            Some(event) = merged.next(), if !merged.is_empty() => outbound.event(event, &mut batch),
            () = tx.closed() => return,
            () = &mut stop => return,
        }
        if !orders_open && merged.is_empty() && batch.is_empty() {
            return;
        }
        // Whatever else is ready goes in the same message.
        while batch.len() < max {
            if let Ok(order) = orders.try_recv() {
                outbound.order(order, &mut merged, &mut batch);
                continue;
            }
            match merged.next().now_or_never() {
                Some(Some(event)) => outbound.event(event, &mut batch),
                _ => break,
            }
        }
        if batch.is_empty() {
            continue;
        }
        if tx
            .send(Ok(build(std::mem::take(&mut batch))))
            .await
            .is_err()
        {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use futures::StreamExt;

    use super::*;

    #[derive(Debug, PartialEq)]
    struct Op(u8, &'static str);

    impl Ranked for Op {
        fn rank(&self) -> u8 {
            self.0
        }
    }

    #[test]
    fn a_batch_never_reorders_fields() {
        let mut pending: VecDeque<Op> = [
            Op(0, "subscribe a"),
            Op(2, "command a"),
            Op(2, "command b"),
            Op(3, "end b"),
            // Ranked before `end b`: applying it in the same message would put it first.
            Op(1, "unsubscribe b"),
            Op(0, "subscribe b"),
            Op(2, "command b"),
        ]
        .into();
        let names = |b: Vec<Op>| b.into_iter().map(|o| o.1).collect::<Vec<_>>();
        assert_eq!(
            names(next_batch(&mut pending, 100)),
            ["subscribe a", "command a", "command b", "end b"]
        );
        assert_eq!(names(next_batch(&mut pending, 100)), ["unsubscribe b"]);
        assert_eq!(
            names(next_batch(&mut pending, 100)),
            ["subscribe b", "command b"]
        );
        assert!(pending.is_empty());
    }

    #[test]
    fn a_batch_holds_at_most_max() {
        let mut pending: VecDeque<Op> = (0..7).map(|_| Op(2, "command")).collect();
        assert_eq!(next_batch(&mut pending, 5).len(), 5);
        assert_eq!(next_batch(&mut pending, 5).len(), 2);
        assert!(next_batch(&mut pending, 5).is_empty());
    }

    #[tokio::test]
    async fn the_stream_takes_what_is_queued_and_ends_with_the_queue() {
        let (tx, rx) = mpsc::unbounded_channel();
        for k in 0..5 {
            tx.send(Op(2, ["a", "b", "c", "d", "e"][k])).unwrap();
        }
        tx.send(Op(0, "again")).unwrap();
        drop(tx);
        let sizes: Vec<usize> = requests(rx, 3, |b: Vec<Op>| b.len()).collect().await;
        // Queued before the first poll: 3 (max), then 2 (the rank drops at "again"), then 1.
        assert_eq!(sizes, [3, 2, 1]);
    }
}
