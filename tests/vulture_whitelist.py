"""Names that vulture (`make lint`) would report as unused but that are used where it cannot
see: by a protocol, a framework, or a plug-in outside this repository. Never imported or run;
vulture reads it with the code, and each name here counts as used."""

from html.parser import HTMLParser

from filterpy.kalman import EnsembleKalmanFilter

import workbench
from controllers import base, estimators, qp_casadi, zero_force
from tests import conftest, test_browser, test_estimator_options, test_hangs
from tests.helpers import search_controllers, verdict_controllers
from workbench import gym
from workbench.report import experiment_figures
from workbench.sim import step_core
from workbench.study import experiments
from workbench.study.search import trial_store

base.Observation.eta_r_next  # interface fields: plug-in laws read the one-step preview
base.Observation.a_r_next  # (ObservationBatch has the same fields for batched laws)
base.BatchController  # the protocol a batched law implements; named in docs and type hints
qp_casadi.CasadiBackend._fn  # holds the CasADi Function alive while its buffer is evaluated
EnsembleKalmanFilter.Q  # filterpy's filter reads the process noise the benchmark sets on it
workbench.__getattr__  # module hooks (PEP 562): the lazy public names of `import workbench`
workbench.__dir__
experiments.KINDS  # the values Experiment.kind takes, named in its docstring
test_browser.pytestmark  # pytest reads a module's marks
conftest.pytest_collection_modifyitems  # a pytest hook, called by pytest by its name
HTMLParser.handle_starttag  # parser callbacks that HTMLParser.feed calls in the report tests
HTMLParser.handle_endtag
HTMLParser.handle_data
estimators.RawEstimator  # built by name from estimator_registry.BUILTINS
zero_force.ZeroForceController  # built by name from the controller registry's BUILTINS
verdict_controllers.PushAway  # loaded by path from a study file in tests/test_verdict.py
test_estimator_options.lone  # a pytest fixture, used by naming it as a test's argument
# drawings registered by @drawer and called through experiment_figures.DRAWERS by name
experiment_figures.tracking_per_cell
experiment_figures.panels_3d_per_sampling_time
experiment_figures.panels_3d_per_case
experiment_figures.errors_per_case
experiment_figures.bench_tables
experiment_figures.step_time_distribution
test_hangs.quick_kill  # a pytest fixture, used by naming it as a test's argument
gym.AUVEnv.observation_space  # gymnasium's Env contract: agents and check_env read them
gym.AUVEnv.action_space
# fields of the step core's settings tuple, read by position in the compiled loop
step_core.Settings.cos_psi
step_core.Settings.sin_psi
step_core.Settings.force_noise
step_core.Settings.velocity_kick
# search: the planted controllers are loaded by path (`file.py:Class`) by the search tests
search_controllers.LimitedPD
search_controllers.SlowShiftedPD
# search: the stored trials as an optuna study, for a user's own analysis (docs/search.md)
trial_store.optuna_study
