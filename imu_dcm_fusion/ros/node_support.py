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

"""The node's parameter handling: specs, descriptors, and where an override came from.

Kept apart from :mod:`imu_dcm_fusion.ros.node` so that the node is a thin
shell; the input rules live in :mod:`imu_dcm_fusion.ros.stamps` and the sample
pipeline in :mod:`imu_dcm_fusion.ros.pipeline`, both without ROS.
"""

import copy
import dataclasses
import enum
import inspect
import re

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import ParameterException
from rclpy.qos import QoSPolicyKind
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.time_source import USE_SIM_TIME_NAME
from rclpy.type_description_service import START_TYPE_DESCRIPTION_SERVICE_PARAM

from imu_dcm_fusion.offline import params_file
from imu_dcm_fusion.ros.sources import EXIT_BAD_PARAMETERS, StartupError


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default, descriptor fields.

    Attributes
    ----------
    name : str
    default : bool, int, float, str or list of float
    description : str
    read_only : bool
        True where a change needs a restart (the source, the device).
    value_range : tuple or None
        Inclusive ``(low, high)`` for numbers.
    choices : tuple of str
        Allowed values of a string parameter, listed in the description.

    """

    name: str
    default: object
    description: str
    read_only: bool = False
    value_range: tuple = None
    choices: tuple = ()

    def descriptor(self):
        """Return the ``rcl_interfaces/ParameterDescriptor`` of this parameter."""
        description = self.description
        if self.choices:
            description += ' One of: ' + ', '.join(repr(c) for c in self.choices) + '.'
        d = ParameterDescriptor(name=self.name, type=parameter_type(self.default),
                                description=description, read_only=self.read_only)
        if self.value_range is not None:
            low, high = self.value_range
            if isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                             to_value=float(high))]
        return d


def parameter_type(value):
    """Return the ``ParameterType`` constant of a Python default value."""
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    # Only float lists: the node has no other array parameter, and an int
    # in a params file's list (1 for 1.0) is the mistake to name.
    if isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    raise TypeError(f'no ROS parameter type for {value!r}')


def attribute_docs(cls):
    """Map each name in a NumPy-style ``Attributes`` section to its text.

    Parameters
    ----------
    cls : type
        A class whose docstring has an ``Attributes`` section.

    Returns
    -------
    dict of str to str
        One line of prose per attribute (the indented lines joined).

    """
    lines = (inspect.getdoc(cls) or '').splitlines()
    docs, name, inside = {}, None, False
    for line in lines:
        if line.strip() == 'Attributes':
            inside = True
            continue
        if not inside or re.fullmatch(r'-+', line.strip()):
            continue
        if line and not line.startswith(' '):
            match = re.match(r'(\w+) :', line)
            if match is None:
                break
            name = match.group(1)
            docs[name] = ''
        elif name is not None and line.strip():
            docs[name] = (docs[name] + ' ' + line.strip()).strip()
    return docs


def dataclass_specs(cls, prefix='', read_only=False):
    """Build one :class:`ParamSpec` per field of a settings dataclass.

    New fields become parameters without touching the node: the type comes
    from the default, the choices of an enum field from the enum, the
    description and range from the field's metadata (``description``,
    ``range`` as ``(low, high, low_inclusive)``) or else the description
    from the class docstring's ``Attributes`` section.

    Parameters
    ----------
    cls : type
        A dataclass whose fields all have defaults.
    prefix : str
        Prepended to every name (``'mpu6050.'`` groups the device settings).
    read_only : bool

    Returns
    -------
    list of ParamSpec

    """
    docs = attribute_docs(cls)
    specs = []
    for field in dataclasses.fields(cls):
        default = field.default
        choices = ()
        if isinstance(default, enum.Enum):
            choices = tuple(member.value for member in type(default))
            default = default.value
        description = field.metadata.get('description') or docs.get(
            field.name, field.name.replace('_', ' '))
        value_range = field.metadata.get('range')
        specs.append(ParamSpec(prefix + field.name, default,
                               description[:1].upper() + description[1:].rstrip('.') + '.',
                               read_only=read_only,
                               value_range=value_range[:2] if value_range else None,
                               choices=choices))
    return specs


# The parameters rclpy's Node declares itself (TimeSource, TypeDescriptionService).
RCLPY_OWN_PARAMETERS = frozenset((USE_SIM_TIME_NAME, START_TYPE_DESCRIPTION_SERVICE_PARAM))


def overridden_names(node):
    """Return the names of the parameter overrides rcl handed ``node``.

    The node must have been made with
    ``automatically_declare_parameters_from_overrides``: each override is
    then a declared parameter, and the rest of the declared ones are
    rclpy's own (:data:`RCLPY_OWN_PARAMETERS`, excluded).  rcl has applied
    its own rules: ``--ros-args`` sections, ``-p``, section wildcards.

    Parameters
    ----------
    node : rclpy.node.Node

    Returns
    -------
    set of str

    """
    return set(node.list_parameters([], 0).names) - RCLPY_OWN_PARAMETERS


QOS_OVERRIDES_PREFIX = 'qos_overrides.'
# What a qos_overrides.<topic>.<publisher|subscription>.<policy> parameter may
# set on the node's data topics: rclpy's default policies (history, depth,
# reliability, as imu_tools' filters take them) and durability.
QOS_OVERRIDING = QoSOverridingOptions((QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH,
                                       QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY))


def create_overridable(create, *args, qos_profile, **kwargs):
    """Make a publisher or subscription that takes its ``qos_overrides`` (:data:`QOS_OVERRIDING`).

    Parameters
    ----------
    create : callable
        The node's ``create_publisher`` or ``create_subscription``.
    *args
        Its positional arguments before the profile: ``msg_type``, ``topic``
        (and the subscription's callback).
    qos_profile : rclpy.qos.QoSProfile
        The endpoint's profile without overrides; rclpy writes the
        overrides into the profile it is given, so it gets a copy.
    **kwargs
        Its other keyword arguments.

    Returns
    -------
    rclpy.publisher.Publisher or rclpy.subscription.Subscription

    Raises
    ------
    imu_dcm_fusion.ros.sources.StartupError
        With exit code ``EXIT_BAD_PARAMETERS`` for an override rclpy cannot
        take (a policy value it does not know, a depth that is no integer,
        a profile the middleware refuses).

    """
    try:
        return create(*args, qos_profile=copy.copy(qos_profile),
                      qos_overriding_options=QOS_OVERRIDING, **kwargs)
    except (RuntimeError, ParameterException) as error:  # rclpy's types for a bad override
        raise StartupError(f'bad qos_overrides for {args[1]}: {error}',
                           EXIT_BAD_PARAMETERS) from None


def release_qos_overrides(node):
    """Undeclare the ``qos_overrides.*`` overrides of ``node``; return their names.

    Made with ``automatically_declare_parameters_from_overrides``, the node
    holds them as plain parameters; undeclared, each is declared again, read
    only and described, by the publisher or subscription that takes it
    (``qos_overriding_options``, :data:`QOS_OVERRIDING`), its value still the
    override.  Those that no endpoint took are then the unknown ones, for
    :func:`refuse_qos_overrides` once the node made its endpoints.

    Parameters
    ----------
    node : rclpy.node.Node

    Returns
    -------
    list of str

    """
    names = sorted(n for n in overridden_names(node) if n.startswith(QOS_OVERRIDES_PREFIX))
    for name in names:
        node.undeclare_parameter(name)
    return names


def refuse_qos_overrides(node, names, argv, config_name):
    """Refuse the ``qos_overrides`` among ``names`` that none of the node's endpoints took.

    A topic the node does not have (a typo, a topic this configuration does
    not publish) or a policy not in :data:`QOS_OVERRIDING` is an unknown
    parameter, as in :func:`declare_parameters`.

    Parameters
    ----------
    node : rclpy.node.Node
    names : sequence of str
        From :func:`release_qos_overrides`.
    argv : sequence of str or None
    config_name : str
        As for :func:`declare_parameters`.

    Returns
    -------
    str
        The names warned of (set only in sections for all nodes),
        comma-separated ('' for none).

    Raises
    ------
    imu_dcm_fusion.ros.sources.StartupError
        For any other unknown name, with exit code ``EXIT_BAD_PARAMETERS``.

    """
    return ', '.join(_refuse_unknown(node, [n for n in names if not node.has_parameter(n)],
                                     argv, config_name))


def ros_args(argv):
    """Return the ``--params-file`` paths and ``-p`` overrides of a command line, as rcl does.

    rcl's forms: ``--ros-args`` sections (each ended by ``--`` or the end),
    ``--params-file FILE``, ``-p``/``--param NAME:=VALUE`` and
    ``-p NODE:NAME:=VALUE``, which only the node matching ``NODE`` takes
    (a plain node name, matched from the root as a section key is, see
    :func:`node_key_matches`: ``-p front_imu:kp:=1`` reaches ``/front_imu``,
    not ``/robot/front_imu``).

    Parameters
    ----------
    argv : sequence of str
        The command line (``sys.argv``).

    Returns
    -------
    tuple of (list of str, list of tuple)
        Parameter files in order, and ``(node_key or None, name, text)``
        of each ``-p``, ``text`` as typed.

    """
    files, params = [], []
    inside = False
    args = list(argv or ())
    for k, arg in enumerate(args):
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside and k + 1 < len(args):
            if arg == '--params-file':
                files.append(args[k + 1])
            elif arg in ('-p', '--param') and ':=' in args[k + 1]:
                target = args[k + 1].split(':=', 1)[0]
                # Parameter names hold no ':'; node names no ':' either.
                node_key, _, name = target.rpartition(':')
                params.append((node_key or None, name, args[k + 1]))
    return files, params


def node_key_matches(key, node_fqn):
    """Tell whether a parameter-file section (or ``-p NODE:``) serves the node ``node_fqn``.

    rcl's rules (ROS 2 design, "Remapping Names"; rclcpp's
    ``resolve_parameter_overrides``): a key without a leading ``/`` is
    taken from the root; ``*`` is exactly one token between slashes, ``**``
    zero or more; any other token, ``foo*`` included, is matched as it is.

    Parameters
    ----------
    key : str
        ``/**``, ``/robot/*``, ``imu_dcm_fusion``, ``/**/front_imu`` ...
    node_fqn : str
        Fully qualified node name (``/robot/front_imu``).

    """
    tokens = (key if key.startswith('/') else '/' + key).split('/')[1:]
    pattern = ''.join('(/[^/]+)*' if token == '**' else '/[^/]+' if token == '*'
                      else '/' + re.escape(token) for token in tokens)
    return re.fullmatch(pattern, node_fqn) is not None


def _is_pattern(key):
    return any(token in ('*', '**') for token in key.split('/'))


def _cli_params(argv, node_fqn):
    """Return ``{name: (node_key, text)}`` of the ``-p`` overrides that reach ``node_fqn``."""
    return {name: (key, text) for key, name, text in ros_args(argv)[1]
            if key is None or node_key_matches(key, node_fqn)}


def _load_params_files(argv):
    """Yield ``(path, node_key, {name: value})`` of each node section in the parameter files."""
    import yaml  # rclpy itself reads parameter files with it
    for path in ros_args(argv)[0]:
        try:
            with open(path) as f:
                tree = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError):
            continue  # rcl refuses these files before the node exists
        for key, values in params_file.node_sections(tree):
            yield path, key, values


def parameter_origin(name, argv, node_fqn):
    """Say where a parameter override came from: ``-p`` or which ``--params-file``.

    Parameters
    ----------
    name : str
        A parameter name (``mpu6050.bus``).
    argv : sequence of str
    node_fqn : str
        Fully qualified node name: only overrides that reach it count.

    Returns
    -------
    str
        ``"-p kp:=2"``, ``"--params-file /path/file.yaml"``, or ``''``.

    """
    params = _cli_params(argv, node_fqn)
    if name in params:
        return f'-p {params[name][1]}'
    origin = ''
    for path, key, values in _load_params_files(argv):
        if name in values and node_key_matches(key, node_fqn):
            origin = f'--params-file {path}'  # the last file wins, as in rcl
    return origin


def set_only_for_all_nodes(name, argv, node_fqn):
    """Tell whether ``name`` reaches this node only through sections with wildcards.

    A section such as ``/**`` serves every node of a launch, so it may
    hold other nodes' parameters; a section that names this node, or a
    ``-p`` on its command line (with no node, or naming it), is meant for
    it alone.

    Parameters
    ----------
    name : str
    argv : sequence of str
    node_fqn : str
        Fully qualified node name (``/imu_dcm_fusion``).

    """
    params = _cli_params(argv, node_fqn)
    if name in params and (params[name][0] is None or not _is_pattern(params[name][0])):
        return False
    found = name in params
    for _, key, values in _load_params_files(argv):
        if name in values and node_key_matches(key, node_fqn):
            if not _is_pattern(key):
                return False
            found = True
    return found


def params_file_type_errors(argv, specs, node_fqn):
    """Return messages for values of the wrong type in this node's parameter-file sections.

    rcl merges several ``--params-file`` and drops, without a word, a later
    value whose type differs from an earlier one, so the node checks the
    files itself against its parameter types.

    Parameters
    ----------
    argv : sequence of str
    specs : iterable of ParamSpec
    node_fqn : str
        Fully qualified node name (``/imu_dcm_fusion``), matched against the
        section keys by rcl's rules (:func:`node_key_matches`).

    Returns
    -------
    list of str

    """
    types = {spec.name: parameter_type(spec.default) for spec in specs}
    errors = []
    for path, key, values in _load_params_files(argv):
        if not node_key_matches(key, node_fqn):
            continue
        for name, value in values.items():
            try:
                found = parameter_type(value)
            except TypeError:
                found = None
            if name in types and found != types[name]:
                errors.append(f'{name} (from --params-file {path}) is {value!r}, expected a '
                              f'{TYPE_NAMES[types[name]]}')
    return errors


def origin_note(name, argv, node_fqn):
    """Return ``' (from ORIGIN)'`` for an error message naming a parameter, or ``''``.

    See :func:`parameter_origin`.
    """
    origin = parameter_origin(name, argv, node_fqn)
    return f' (from {origin})' if origin else ''


def declare_parameters(node, specs, argv, config_name):
    """Declare every parameter of ``specs`` on ``node``; refuse what rcl would let pass.

    rcl silently keeps overrides of names never declared, so a typo in a
    parameter file would leave the default in force without a word: such
    a name (found with :func:`overridden_names`: the node must be made
    with ``automatically_declare_parameters_from_overrides``) is an error,
    unless it reaches the node only through a section for all nodes
    (``/**``), which may hold other nodes' names (a warning).
    Values of the wrong type in the node's parameter-file sections are
    errors too (see :func:`params_file_type_errors`).

    Parameters
    ----------
    node : rclpy.node.Node
    specs : sequence of ParamSpec
    argv : sequence of str or None
        The command line, to say where a bad value came from.
    config_name : str
        The package's parameter file that lists the names, for the errors.

    Returns
    -------
    tuple of (dict, str)
        ``{name: value}`` of every parameter, and the ignored names from
        shared sections, comma-separated ('' for none).

    Raises
    ------
    imu_dcm_fusion.ros.sources.StartupError
        With exit code ``EXIT_BAD_PARAMETERS``, naming the parameter and
        where it came from.

    """
    fqn = node.get_fully_qualified_name()
    overridden = overridden_names(node)
    errors = params_file_type_errors(argv, specs, fqn)
    if errors:
        raise StartupError('bad parameter ' + '; '.join(errors), EXIT_BAD_PARAMETERS)
    values = {}
    for spec in specs:
        # One at a time, so that the error names the parameter and its file.
        if spec.name in overridden:
            node.undeclare_parameter(spec.name)  # declared without its descriptor
        try:
            values[spec.name] = node.declare_parameter(
                spec.name, spec.default, spec.descriptor()).value
        except Exception as error:  # rclpy raises one of several types for a bad override
            raise StartupError(f'bad parameter {spec.name}{origin_note(spec.name, argv, fqn)}: '
                               f'{error}', EXIT_BAD_PARAMETERS) from None
    unknown = sorted(overridden - {spec.name for spec in specs})
    shared = _refuse_unknown(node, unknown, argv, config_name)
    for name in shared:
        node.undeclare_parameter(name)  # as if never given: another node's
    return values, ', '.join(shared)


def _refuse_unknown(node, unknown, argv, config_name):
    """Raise for the names of ``unknown`` not only from sections for all nodes; warn of those.

    Returns the names warned of.
    """
    fqn = node.get_fully_qualified_name()
    shared = [n for n in unknown if set_only_for_all_nodes(n, argv, fqn)]
    unknown = [n for n in unknown if n not in shared]
    if unknown:
        raise StartupError('unknown parameter ' + ', '.join(
            f'{name!r}{origin_note(name, argv, fqn)}' for name in unknown)
            + f' (see {config_name} for the names)', EXIT_BAD_PARAMETERS)
    if shared:
        node.get_logger().warn(
            'ignored parameter ' + ', '.join(f'{name!r}{origin_note(name, argv, fqn)}'
                                             for name in shared)
            + ': set for all nodes and not one of this node\'s (another node\'s, or a '
            f'typo? see {config_name} for the names)')
    return shared


TYPE_NAMES = {ParameterType.PARAMETER_BOOL: 'bool (true/false)',
              ParameterType.PARAMETER_INTEGER: 'integer',
              ParameterType.PARAMETER_DOUBLE: 'float (with a decimal point)',
              ParameterType.PARAMETER_STRING: 'string',
              ParameterType.PARAMETER_DOUBLE_ARRAY: 'list of floats (with decimal points)'}
