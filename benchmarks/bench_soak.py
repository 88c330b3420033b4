# Copyright 2026 The imu_dcm_fusion authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Soak, burst and fuzz runs of the installed node (on demand, not a test).

Usage::

    python benchmarks/bench_soak.py soak [--minutes 10] [--rate 1000]
                                         [--burst-rate 5000] [--burst-seconds 10]
    python benchmarks/bench_soak.py fuzz [--messages 100000] [--seed 0]

``soak`` builds the package with colcon into a temporary workspace, starts
the node (``source:=topic``) in its own process on a private ROS domain
(localhost discovery) and feeds it ``sensor_msgs/Imu`` at ``--rate`` from a
publisher in a third process, for ``--minutes``.  This process counts the
``imu/data`` outputs and samples the node's ``/proc/PID``: resident memory
(``VmRSS``), threads (``task/``), open files (``fd/``) and CPU.  Done when:
no message lost (sent = node inputs = outputs), RSS growth under 5 MB after
the warm-up, no growth in threads or open files.  Then a burst at
``--burst-rate`` for ``--burst-seconds``: the node must stay up and report
the overload on ``/diagnostics`` (WARN).

``fuzz`` feeds ``--messages`` random ``sensor_msgs/Imu`` (NaN, Inf, huge,
tiny, negative values, random frame_ids and stamps), serialised and now
and then damaged (truncated, another encapsulation, a broken frame_id),
to the node's own raw subscription callback in this process and checks
that the node is alive, every published output is finite, and
``accepted + rejected == inputs`` on its ``/diagnostics``.

``publish`` (internal) is the publisher process.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO_ROOT / 'test'), str(REPO_ROOT)]  # the harness; the package for fuzz
import node_harness as harness  # noqa: E402

CLOCK_TICKS_HZ = os.sysconf('SC_CLK_TCK')
SAMPLE_PERIOD_S = 5.0
RSS_GROWTH_LIMIT_KB = 5 * 1024


def proc_figures(pid):
    """Return RSS (kB), threads, open files and CPU seconds of a process."""
    status = Path(f'/proc/{pid}/status').read_text()
    rss_kb = int(next(line.split()[1] for line in status.splitlines()
                      if line.startswith('VmRSS:')))
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return {'rss_kb': rss_kb, 'threads': len(os.listdir(f'/proc/{pid}/task')),
            'fds': len(os.listdir(f'/proc/{pid}/fd')),
            'cpu_s': (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_HZ}


def run_publisher(rate_hz, seconds):
    """Publish at ``rate_hz`` for ``seconds`` once the node subscribed; print what was sent."""
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node('soak_publisher')
    pub = node.create_publisher(Imu, 'imu/data_raw', QoSProfile(depth=1000))
    harness.wait_for(lambda: pub.get_subscription_count() > 0, 30.0, 'the node to subscribe')
    time.sleep(1.0)  # the node's reader matches our writer a moment after we match it
    msg = harness.imu_message(0, (0.001, -0.002, 0.003), (0.1, -0.2, 9.8))
    period_s = 1.0 / rate_hz
    total = int(rate_hz * seconds)
    late_s = 0.0
    start_s = time.monotonic()
    for k in range(total):
        delay_s = start_s + k * period_s - time.monotonic()
        if delay_s > 0:
            time.sleep(delay_s)
        else:
            late_s = max(late_s, -delay_s)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        pub.publish(msg)
    elapsed_s = time.monotonic() - start_s
    time.sleep(0.5)  # let the last messages go out before the writer is destroyed
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({'sent': total, 'seconds': elapsed_s, 'max_late_ms': 1e3 * late_s}),
          flush=True)
    return 0


class Monitor:
    """Count the node's outputs, keep its diagnostics, sample its /proc entry."""

    def __init__(self, domain_id, pid):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu

        self.pid = pid
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('soak_monitor', context=self.context)
        self.outputs = 0
        self.diagnostics = []
        self.sub = self.node.create_subscription(Imu, 'imu/data', self._on_output,
                                                 QoSProfile(depth=10000))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      QoSProfile(depth=100))
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.samples = []

    def _on_output(self, msg):
        self.outputs += 1

    def _on_diagnostics(self, msg):
        status = msg.status[0]
        self.diagnostics.append((status.level, status.message,
                                 {kv.key: kv.value for kv in status.values}))

    def spin_while(self, process, label):
        """Spin and sample until ``process`` ends; return its stdout."""
        next_sample_s = time.monotonic()
        while process.poll() is None:
            self.executor.spin_once(timeout_sec=0.05)
            if time.monotonic() >= next_sample_s:
                self.samples.append((label, time.monotonic(), proc_figures(self.pid)))
                next_sample_s += SAMPLE_PERIOD_S
        quiet_until_s = time.monotonic() + 2.0  # outputs and a diagnostics period in flight
        while time.monotonic() < quiet_until_s:
            self.executor.spin_once(timeout_sec=0.05)
        self.samples.append((label, time.monotonic(), proc_figures(self.pid)))
        return process.stdout.read()

    def close(self):
        """Stop spinning and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def soak(args):
    """Run the soak and the burst; print the figures; return 0 when all limits hold."""
    domain_id = harness.session_domain_id()
    with tempfile.TemporaryDirectory(prefix='bench_soak_') as tmp:
        install = harness.build_workspace(Path(tmp) / 'ws')
        env = harness.node_environment(install, domain_id)
        params = str(harness.share_dir(install) / 'config' / 'imu_dcm_fusion.yaml')
        node = harness.NodeProcess([str(harness.executable(install)), '--ros-args',
                                    '--params-file', params, '-p', 'source:=topic'],
                                   env, Path(tmp) / 'node.log')
        monitor = Monitor(domain_id, node.pid)
        try:
            harness.wait_for(lambda: monitor.sub.get_publisher_count() > 0, 30.0,
                             'the node to publish imu/data')
            publisher = [sys.executable, __file__, 'publish']
            soak_s = 60.0 * args.minutes
            out = monitor.spin_while(subprocess.Popen(
                publisher + ['--rate', str(args.rate), '--seconds', str(soak_s)],
                env=env, stdout=subprocess.PIPE, text=True), 'soak')
            sent = json.loads(out)
            outputs_soak = monitor.outputs
            inputs_soak = int(monitor.diagnostics[-1][2]['inputs'])
            diag_soak = len(monitor.diagnostics)

            out = monitor.spin_while(subprocess.Popen(
                publisher + ['--rate', str(args.burst_rate), '--seconds',
                             str(args.burst_seconds)],
                env=env, stdout=subprocess.PIPE, text=True), 'burst')
            burst = json.loads(out)
            alive = node.process.poll() is None
            burst_diag = monitor.diagnostics[diag_soak:]
            overload_warned = any(level == b'\x01' and 'input overload' in message
                                  for level, message, _ in burst_diag)
            last = monitor.diagnostics[-1][2]
            code = node.interrupt()
        finally:
            monitor.close()
            node.stop()
        log = node.log_path.read_text() if node.log_path.exists() else ''

    soak_samples = [s for s in monitor.samples if s[0] == 'soak']
    warmup_s = min(60.0, soak_s / 5.0)
    after_warmup = [s for s in soak_samples if s[1] - soak_samples[0][1] >= warmup_s]
    first, end = after_warmup[0][2], soak_samples[-1][2]
    window_s = soak_samples[-1][1] - after_warmup[0][1]
    rss_growth_kb = end['rss_kb'] - first['rss_kb']
    peak_rss_kb = max(s[2]['rss_kb'] for s in after_warmup)
    lost = sent['sent'] - outputs_soak
    figures = {
        'soak': {'minutes': args.minutes, 'rate_hz': args.rate, 'sent': sent['sent'],
                 'node_inputs': inputs_soak, 'outputs_received': outputs_soak, 'lost': lost,
                 'publisher_max_late_ms': round(sent['max_late_ms'], 2),
                 'warmup_s': warmup_s,
                 'rss_kb_after_warmup': first['rss_kb'], 'rss_kb_end': end['rss_kb'],
                 'rss_kb_peak': peak_rss_kb, 'rss_growth_kb': rss_growth_kb,
                 'rss_kb_start': soak_samples[0][2]['rss_kb'],
                 'threads_start': soak_samples[0][2]['threads'], 'threads_end': end['threads'],
                 'fds_start': soak_samples[0][2]['fds'], 'fds_end': end['fds'],
                 'cpu_percent': round(100.0 * (end['cpu_s'] - first['cpu_s']) / window_s, 1)},
        'burst': {'rate_hz': args.burst_rate, 'seconds': args.burst_seconds,
                  'sent': burst['sent'], 'achieved_rate_hz': round(burst['sent']
                                                                   / burst['seconds']),
                  'node_inputs': int(last['inputs']) - inputs_soak,
                  'outputs_received': monitor.outputs - outputs_soak,
                  'alive_after': alive, 'overload_reported': overload_warned,
                  'input overloads': last['input overloads'],
                  'diagnostics': [m for level, m, _ in burst_diag if level != b'\x00'][:3]},
        'exit_code': code,
    }
    print(json.dumps(figures, indent=2))
    ok = (lost == 0 and rss_growth_kb < RSS_GROWTH_LIMIT_KB
          and end['threads'] <= soak_samples[0][2]['threads']
          and end['fds'] <= soak_samples[0][2]['fds'] and alive and overload_warned
          and code == 0)
    if not ok:
        print('FAILED; node log tail:\n' + '\n'.join(log.splitlines()[-20:]))
    return 0 if ok else 1


def fuzz(args):
    """Run the in-process fuzz of the message handler; print the figures."""
    result = harness.fuzz_handler(args.messages, seed=args.seed)
    values = result['values']
    rejected = {k: int(v) for k, v in values.items() if k.startswith('rejected: ')}
    caveats = {k: int(v) for k, v in values.items() if k.startswith('caveat: ')}
    inputs, accepted = int(values['inputs']), int(values['accepted'])
    total = int(values['rejected total'])
    ok = (inputs == args.messages and accepted + total == inputs
          and sum(rejected.values()) == total)
    print(json.dumps({'messages': args.messages, 'inputs': inputs, 'accepted': accepted,
                      'rejected total': total, 'outputs checked finite': result['outputs'],
                      'time resets': int(values['time resets']), 'rejected': rejected,
                      'caveats': caveats, 'handler_us_per_message':
                      round(1e6 * result['seconds'] / args.messages, 1),
                      'invariant accepted + rejected == inputs': ok}, indent=2))
    return 0 if ok else 1


def main(argv=None):
    """Parse the command line and run one mode."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='mode', required=True)
    p = sub.add_parser('soak')
    p.add_argument('--minutes', type=float, default=10.0)
    p.add_argument('--rate', type=float, default=1000.0)
    p.add_argument('--burst-rate', type=float, default=5000.0)
    p.add_argument('--burst-seconds', type=float, default=10.0)
    p = sub.add_parser('fuzz')
    p.add_argument('--messages', type=int, default=100_000)
    p.add_argument('--seed', type=int, default=0)
    p = sub.add_parser('publish')
    p.add_argument('--rate', type=float, required=True)
    p.add_argument('--seconds', type=float, required=True)
    args = parser.parse_args(argv)
    if args.mode == 'publish':
        return run_publisher(args.rate, args.seconds)
    return soak(args) if args.mode == 'soak' else fuzz(args)


if __name__ == '__main__':
    sys.exit(main())
