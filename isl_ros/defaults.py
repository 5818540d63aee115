"""The parameters the published runs use, per robot and Table 1 row: one table.

``learn``, the learner node (radius, sigma, local_fit: ``node_llm``) and the
babbler (sst_samples) read their defaults from here, the benchmarks too, so a
published figure is what ``ros2 run isl_ros learn --robot R --task T
--max-samples N`` gives without extra ``--param`` flags, and a graph started
by hand (``ros2 run isl_ros learner --ros-args -p robot:=R``) learns the same way.

* ``SST_SAMPLES``: valid torques of the SST exploration per robot.  The SST is
  explored before bootstrapping and a torque outside it goes to its nearest
  vertex, so a hull from too few points starves targets whose torque lies
  outside it (3R: 200 points -> 3.8 mm, 1000 -> 0.4 mm).
* ``LLM``: the Local Linear Map's hyper-parameters per robot (the radius must
  follow the task's size), on top of ``learners.llm.ONLINE_DEFAULTS``.  The
  published runs fit each prototype's local linear model exactly
  (``local_fit='rls'``: weighted recursive least squares over all its samples,
  i.e. the 1/n-decaying step of the exact Gauss-Newton update) instead of the
  paper's constant-rate gradient step (Eq. 4).  With the gradient step the
  late error keeps fluctuating around the paper's figure, so a tick depended
  on where a run stopped (2r_6x3: 7.8e-5 m at 40,000 samples, 1.07e-4 m at
  60,000); with the exact fit it settles and stays (``bench/llm_schedule.py``,
  ``bench/results/llm_schedule/``).
* ``BUDGET``: the documented sample budget per Table 1 row and learner.  The
  LLM's are about 2-5x the samples from which its plain-loop learning curve
  meets the row and stays there (``bench/results/llm_schedule/``: 2r_6x3 from
  3,000-6,000 in three seeds, 2r_15x12 from 1,500, the 3R rows from
  3,000-6,000, the 4R from 3,750), and ``bench/llm_budgets.py`` checks the live
  graph at the budget and at 1.5x it (``bench/results/llm_budgets.md``).
"""
from isl_ros.learners.llm import ONLINE_DEFAULTS

SST_SAMPLES = {'2r': 200, '3r': 1000, '4r': 1000}
SST_SAMPLES_TRIG = 200

LLM = {
    '2r': {'radius': 0.05, 'sigma': 0.025, 'local_fit': 'rls'},
    '3r': {'radius': 0.08, 'sigma': 0.04, 'local_fit': 'rls'},
    '4r': {'radius': 0.1, 'sigma': 0.05, 'local_fit': 'rls'},
}

BUDGET = {
    'llm': {'2r_6x3': 15000, '2r_15x12': 5000, '3r_17x11': 20000, '3r_6x5x1.8': 15000,
            '3r_17x4x11': 15000, '4r_16x16x2.5': 15000},
    'trig': {'2r_6x3': 300, '2r_15x12': 300, '3r_17x11': 600, '3r_6x5x1.8': 600,
             '3r_17x4x11': 600, '4r_16x16x2.5': 1500},
}


def robot_of(task):
    return task.split('_')[0]


# any other arm (e.g. learn --urdf): the exact local fit, the node's radius
LLM_ANY = {'local_fit': 'rls'}


def llm_hyper(robot):
    """The LLM's constructor arguments for ``robot`` (ONLINE_DEFAULTS with the robot's row, or LLM_ANY)."""
    return {**ONLINE_DEFAULTS, **LLM.get(robot, LLM_ANY)}


AUTO = 'auto'          # a node parameter left to the published runs' value
DEFAULT_ROBOT = '2r'   # the arm node's default robot: the one a node without ``robot`` is for


def node_llm(robot, radius=0.0, sigma=0.0, local_fit=AUTO):
    """The learner node's radius, sigma and local_fit: radius 0 and local_fit 'auto' are the published
    runs' values for ``robot`` ('' = DEFAULT_ROBOT; :func:`llm_hyper`), sigma 0 is radius/2 (every
    published row has it so); explicit values are kept."""
    hyper = llm_hyper(robot or DEFAULT_ROBOT)
    radius = radius or hyper['radius']
    return {'radius': radius, 'sigma': sigma or radius / 2,
            'local_fit': hyper['local_fit'] if local_fit == AUTO else local_fit}


def sst_samples(robot, learner='llm'):
    """Valid torques of the SST exploration a published run uses."""
    return SST_SAMPLES_TRIG if learner == 'trig' else SST_SAMPLES.get(robot, 1000)


def for_task(task, learner='llm'):
    """{'hyper', 'budget', 'sst_samples'} of the published run of Table 1 row ``task``."""
    robot = robot_of(task)
    if task not in BUDGET.get(learner, {}):
        raise ValueError(f'no published {learner} run for task {task!r}')
    return {'hyper': llm_hyper(robot) if learner == 'llm' else {}, 'budget': BUDGET[learner][task],
            'sst_samples': sst_samples(robot, learner)}


def learner_params(robot, learner='llm'):
    """The learner node's parameters for ``robot`` (a dict to merge into its parameter overrides)."""
    return dict(llm_hyper(robot)) if learner == 'llm' else {}
