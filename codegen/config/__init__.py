"""TOML configuration -> frozen dataclasses (``Config``); every error a ``ConfigError(field, reason)``.

The package hands on the names of its modules: ``schema`` (the sections, each key with its unit,
bounds and doc), ``parse`` (file and TOML -> typed values, the read limits), ``validate`` (the
checks, driven by the schema's metadata), ``prefix`` (the C names a prefix gives), ``write``
(Config -> tables -> TOML) and ``document`` (``Config``, ``parse_config``, ``load_config``).
"""
from ..constants import KINDS as KINDS  # the controller laws (codegen.constants: --help needs them, not this package)
from ..errors import ConfigError as ConfigError
from .document import Config as Config
from .document import check_config as check_config
from .document import load_config as load_config
from .document import parse_config as parse_config
from .parse import CONFIG_MAX_BYTES as CONFIG_MAX_BYTES
from .parse import check_real as check_real
from .parse import did_you_mean as did_you_mean
from .parse import plant_key_kinds as plant_key_kinds
from .parse import read_config_text as read_config_text
from .prefix import C_KEYWORDS as C_KEYWORDS
from .prefix import C_STD_HEADERS as C_STD_HEADERS
from .prefix import CPP_KEYWORDS as CPP_KEYWORDS
from .prefix import PREFIX_MAX_LEN as PREFIX_MAX_LEN
from .prefix import PROJECT_FILE_NAMES as PROJECT_FILE_NAMES
from .prefix import prefix_names as prefix_names
from .prefix import reserved_by as reserved_by
from .prefix import validate_prefix as validate_prefix
from .prefix import validate_prefixes as validate_prefixes
from .schema import CLOCK_MAX as CLOCK_MAX
from .schema import DISCRETIZATIONS as DISCRETIZATIONS
from .schema import DURATION_MAX as DURATION_MAX
from .schema import IDENTIFY_FREE as IDENTIFY_FREE
from .schema import INT_MAX as INT_MAX
from .schema import LOAD_MAX as LOAD_MAX
from .schema import MIN_DURATION as MIN_DURATION
from .schema import NUMBER_FORMATS as NUMBER_FORMATS
from .schema import OBSERVER_WT_MAX as OBSERVER_WT_MAX
from .schema import REAL_MAX as REAL_MAX
from .schema import REAL_MIN as REAL_MIN
from .schema import REQUIRED_CONTROLLER_KEYS as REQUIRED_CONTROLLER_KEYS
from .schema import ROBUST_DURATION_MAX as ROBUST_DURATION_MAX
from .schema import ROBUST_SAMPLES_MAX as ROBUST_SAMPLES_MAX
from .schema import ROBUST_SETTLED_STEPS_MIN as ROBUST_SETTLED_STEPS_MIN
from .schema import RUN_STEPS_MAX as RUN_STEPS_MAX
from .schema import SAMPLE_TIME_MAX as SAMPLE_TIME_MAX
from .schema import SAMPLE_TIME_MIN as SAMPLE_TIME_MIN
from .schema import SECTIONS as SECTIONS
from .schema import SENSOR_BIAS_MAX as SENSOR_BIAS_MAX
from .schema import SENSOR_NOISE_MAX as SENSOR_NOISE_MAX
from .schema import TABLE_SECTIONS as TABLE_SECTIONS
from .schema import TUNE_BUDGET_MAX as TUNE_BUDGET_MAX
from .schema import TUNE_SAMPLES_MAX as TUNE_SAMPLES_MAX
from .schema import VALVE_TAU_MAX as VALVE_TAU_MAX
from .schema import VECTORS_MAX as VECTORS_MAX
from .schema import ControllerConfig as ControllerConfig
from .schema import FirmwareConfig as FirmwareConfig
from .schema import IdentifyConfig as IdentifyConfig
from .schema import PidConfig as PidConfig
from .schema import PlantConfig as PlantConfig
from .schema import RangesConfig as RangesConfig
from .schema import ReferenceConfig as ReferenceConfig
from .schema import RobustConfig as RobustConfig
from .schema import Spec as Spec
from .schema import StcConfig as StcConfig
from .schema import TargetConfig as TargetConfig
from .schema import TuneConfig as TuneConfig
from .schema import UncertaintyConfig as UncertaintyConfig
from .schema import VerifyConfig as VerifyConfig
from .schema import spec_of as spec_of
from .validate import check_duration as check_duration
from .validate import check_robust_duration as check_robust_duration
from .validate import default_duration as default_duration
from .validate import robust_duration as robust_duration
from .write import config_table as config_table
from .write import config_to_toml as config_to_toml
from .write import moved_config as moved_config
from .write import without_header_block as without_header_block
