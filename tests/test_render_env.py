"""The process environment a campaign worker gets (sim/sensors/render/env.py): a one-thread
worker keeps every thread of its own work to one core, the renderer's helper thread included."""

from sim.sensors.render.env import side_thread_allowed, single_thread_workers, worker_env


def test_one_thread_workers_also_drop_the_renderers_side_thread(monkeypatch):
    env = worker_env(single_thread=True)
    assert env["LP_NUM_THREADS"] == "1" and env["ENCSIM_CV_THREADS"] == "1" and env["NUMBA_NUM_THREADS"] == "1"
    assert env["ENCSIM_RENDER_SIDE_THREAD"] == "0"
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert not side_thread_allowed()


def test_a_process_of_its_own_keeps_the_side_thread(monkeypatch):
    env = worker_env(single_thread=False)
    assert "ENCSIM_RENDER_SIDE_THREAD" not in env and "LP_NUM_THREADS" not in env
    monkeypatch.delenv("ENCSIM_RENDER_SIDE_THREAD", raising=False)
    assert side_thread_allowed()


def test_workers_are_single_threaded_when_two_share_the_machine(monkeypatch):
    monkeypatch.delenv("ENCSIM_WORKER_THREADS", raising=False)
    assert not single_thread_workers(1) and single_thread_workers(2)
    monkeypatch.setenv("ENCSIM_WORKER_THREADS", "1")
    assert single_thread_workers(1)
    monkeypatch.setenv("ENCSIM_WORKER_THREADS", "0")
    assert not single_thread_workers(2)
