"""Who may speak to the learner, and in order (dist_tlc/liveness.py), without a learner or a transport."""
from __future__ import annotations

from dist_tlc.liveness import Senders


def test_duplicates_are_refused_and_gaps_counted_per_process():
    s = Senders()
    answers = [s.admit(0, 7, seq) for seq in (1, 2, 5, 5, 4)]  # 3 and 4 lost in transit; 5 repeated; 4 late
    assert answers == [None, None, None, "duplicate", "duplicate"]
    assert s.seq_gaps == 2 and s.last_seq[0] == (7, 5)
    assert s.admit(0, 8, 1) is None and s.admit(0, 8, 2) is None  # a new process starts its own sequence
    assert s.admit(1, 3, 10) is None  # another sender: its first number is not a gap
    assert s.seq_gaps == 2
    assert Senders(seq_gaps=5).seq_gaps == 5  # a resumed run goes on counting


def test_an_id_the_supervisor_runs_only_speaks_through_its_processes():
    s = Senders()
    s.started(0, 41)
    assert s.admit(0, 99, 1) == "unknown_process" and 0 not in s.last_seq  # forged: no place in the sequence
    assert s.admit(0, 41, 1) is None and s.current(0, 41)
    s.started(0, 42)  # restarted: the old process may still speak, but keeps nothing alive
    assert s.admit(0, 41, 2) is None and not s.current(0, 41) and s.current(0, 42)
    assert s.current(5, 1234)  # an id the supervisor does not run (a remote actor) is not bound


def test_liveness_is_what_was_heard_and_what_was_worked():
    s = Senders()
    s.heard(0, now=10.0, work=False)
    assert s.last_seen == {0: 10.0} and s.last_work == {}
    s.heard(0, now=12.0, work=True)
    assert s.last_work == {0: 12.0}
    assert s.last_heard(0, since=11.0) == 12.0 and s.last_heard(0, since=20.0) == 20.0  # not before its start
    assert s.last_heard(3, since=5.0) == 5.0  # never heard: silent since it started
    assert s.worked_since(0, 12.0) and not s.worked_since(0, 12.5) and not s.worked_since(3, 0.5)
