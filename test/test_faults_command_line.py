"""Bad command lines and environments: exit 1, one clear line, no traceback.

Each executable runs as ``ros2 run`` would start it (``python -m flex_deploy_sim.ros.<m>``)
with a ``--ros-args`` command line that rcl cannot parse (a list of mixed types) or that
gives a parameter a value of another type; every run must end before the node spins, with
exit code 1, the parameter and what is wrong named, and no traceback. The runs start
together (a module fixture) on a domain of their own.
"""

from concurrent.futures import ThreadPoolExecutor
import sys

from domains import domain_id
from fault_harness import child_env, run_cli
import pytest

# Domains 230..231: apart from the other node test modules'.
DOMAIN_ID = domain_id(230, 2)
MIXED = 'the ROS arguments are invalid'
TYPE = 'expecting type'

RUNS = {
    'sim_node_mixed_list': ('sim_node', ['-p', 'scenario_overrides:=[a,1]'],
                            [MIXED, 'scenario_overrides:=[a,1]', 'Sequence should be of '
                             'same type']),
    'sim_node_scalar_overrides': ('sim_node', ['-p', 'scenario_overrides:=5'],
                                  ['parameter scenario_overrides must be a list of strings',
                                   'got 5 (of type int)']),
    'sim_node_bool_overrides': ('sim_node', ['-p', 'scenario_overrides:=true'],
                                ['got True (of type bool)']),
    'sim_node_string_duration': ('sim_node', ['-p', 'duration:=abc'],
                                 ["parameter 'duration'", "'STRING'", TYPE, "'DOUBLE'"]),
    'sim_node_double_int': ('sim_node', ['-p', 'modal.n_modes:=2.5'],
                            ["parameter 'modal.n_modes'", TYPE, "'INTEGER'"]),
    'sim_node_array_string': ('sim_node', ['-p', 'record_path:=[1,2]'],
                              ["parameter 'record_path'", 'INTEGER_ARRAY', TYPE]),
    'replay_mixed_list': ('replay', ['/nonexistent.mcap', '--ros-args', '-p', 'a:=[a,1]'],
                          [MIXED, 'a:=[a,1]']),
    'attitude_hold_mixed_list': ('attitude_hold', ['-p', 'a:=[a,1]'], [MIXED]),
    'attitude_hold_string_gain': ('attitude_hold', ['-p', 'kp:=abc'],
                                  ["parameter 'kp'", TYPE, "'DOUBLE'"]),
    # ROS_DOMAIN_ID beyond Fast DDS's ports (RUN_ENV): refused before the middleware starts.
    'sim_node_domain_233': ('sim_node', [], ['ROS_DOMAIN_ID=233 is out of range 0..232']),
    'attitude_hold_domain_233': ('attitude_hold', [], ['ROS_DOMAIN_ID=233 is out of']),
}
RUN_ENV = {'sim_node_domain_233': {'ROS_DOMAIN_ID': 233},
           'attitude_hold_domain_233': {'ROS_DOMAIN_ID': 233}}


def _argv(module, args):
    head = [sys.executable, '-m', f'flex_deploy_sim.ros.{module}']
    return head + (args if module == 'replay' else ['--ros-args', *args])


@pytest.fixture(scope='module')
def ran():
    """Start every run of RUNS at once; return name -> a function giving its Finished."""
    env = child_env(ROS_DOMAIN_ID=DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {name: pool.submit(run_cli, None, argv=_argv(module, args), timeout=120,
                                     env={**env, **{k: str(v) for k, v in
                                                    RUN_ENV.get(name, {}).items()}})
                   for name, (module, args, _) in RUNS.items()}
        yield {name: future.result for name, future in futures.items()}


@pytest.mark.parametrize('name', sorted(RUNS))
def test_a_wrongly_typed_parameter_is_one_clear_line(ran, name):
    """Exit 1, the parameter and the type (or rcl's reason) named, no traceback."""
    ran[name]().assert_clean(1, *RUNS[name][2])
