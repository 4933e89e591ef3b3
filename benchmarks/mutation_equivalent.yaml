# Mutants that survive because they cannot change what the code does (read by python -m benchmarks.mutation).
# id: the runner's mutant id (function + changed lines, printed with each survivor); module: its name in
# benchmarks/mutation/modules.py; change: the mutated line, for the reviewer; reason: why no test can fail.

- id: 218afd3d38fe
  module: codec
  change: "_any_spec: self._tx_counter.setdefault(None, 0)"
  reason: >-
    Adds an unused key to the private counter map and leaves the message's counter unset; encode() reads
    it with .get(name, 0), so the first counter is 0 either way.
- id: 7ccf9a546d86
  module: codec
  change: "_any_spec: self._tx_counter.setdefault(0)"
  reason: >-
    Same as above with the key 0: the message's counter stays unset and encode() reads it as 0.
- id: 6da5c57ba4c2
  module: codec
  change: "encode: spec = self.tx_specs.get(name) and self._any_spec(name)"
  reason: >-
    encode_data() has already registered the message, so the spec exists; _any_spec(name) rebuilds the
    same spec (same frame ID) and leaves the counter as it is. Slower, the same frame.
- id: c06f23f6fa22
  module: codec
  change: "encode: spec = self.tx_specs.get(None) or self._any_spec(name)"
  reason: >-
    The lookup misses and _any_spec(name) rebuilds the same spec for the same message: the same frame ID.
- id: 0409b1410346
  module: codec
  change: "encode: spec = self.tx_specs.get(name) or self._any_spec(None)"
  reason: >-
    encode_data() (called just before) registered `name` in tx_specs, so the left side is always a spec
    and the right side never runs.
- id: bce36eabef33
  module: codec
  change: "check: spec.msg.decode(bytes(data), decode_choices=None, scaling=True)"
  reason: >-
    cantools tests decode_choices for truth: None and False both give the raw numbers, not choice names.
- id: 1a23edb5f2eb
  module: codec
  change: "check: spec.msg.decode(bytes(data), decode_choices=False, )"
  reason: >-
    scaling=True is cantools' default: dropping the argument decodes the same scaled values.
- id: 3bdc36edab71
  module: limiter
  change: "_clamp: if not (v >= 0.0)"
  reason: >-
    Differs only at v = 0.0 (or -0.0), where both branches return zero (-0.0 == 0.0; the DBC encodes both as
    raw 0).
- id: baffd205b6b2
  module: limiter
  change: "_clamp: return v if v <= self.r else self.r"
  reason: Differs only at v == r, where both branches return r.
- id: 158e291f654e
  module: limiter
  change: "disengaged: self.value = out if out >= 0.0 else 0.0"
  reason: Differs only at out == 0.0, where both branches give 0.0.
- id: 41654ff36025
  module: limiter
  change: "disengaged: (dt if dt >= 0.0 else 0.0)"
  reason: Differs only at dt == 0.0, where both branches give 0.0.
- id: e2aa5eb54dd4
  module: limiter
  change: "engaged: target = cap if cap >= 0.0 else 0.0"
  reason: Differs only at cap == 0.0 (or -0.0), where both give a zero target.
- id: 31ed111d2121
  module: limiter
  change: "engaged: if cap is not None and cap <= target"
  reason: Differs only at cap == target, where lowering the target to the cap leaves it the same.
- id: 505f066dab80
  module: limiter
  change: "engaged: if target < prev or dt <= 0.0"
  reason: >-
    At target == prev with dt > 0 the rise branch computes a positive step, overshoots, and lands on the
    target with rate (target - prev) / dt = 0: the same command and rate as the hold branch.
- id: b49332764ad0
  module: limiter
  change: "engaged: out = target if target < prev else prev"
  reason: Differs only at target == prev, where both are the same value.
- id: d24ec73a09d4
  module: limiter
  change: "engaged: if rate >= self.max_accel"
  reason: Differs only at rate == max_accel, where capping sets it to the same value.
- id: 8b5a85f073e4
  module: limiter
  change: "engaged: if out > target"
  reason: >-
    Differs only when prev + rate * dt lands exactly on the target: the command is the target either way
    and the kept rate equals (target - prev) / dt up to rounding.
- id: 169be9aa5046
  module: codec
  change: "encode_data: values[\"CHECKSUM\"] = 1"
  reason: >-
    The placeholder fills only the last byte, which the CRC (computed over the bytes before it) then
    overwrites: the frame is the same.
- id: a79a104109f0
  module: codec
  change: "encode_data: spec.msg.encode(values, scaling=True, padding=None, strict=True)"
  reason: "cantools tests padding for truth: None and False both leave unused bits 0."
- id: 4ac65f430a0d
  module: codec
  change: "encode_data: spec = self.tx_specs.get(None) or self._any_spec(name)"
  reason: The lookup misses and _any_spec(name) rebuilds the same spec for the same message.
- id: 80133bc4f553
  module: codec
  change: "encode_data: spec.msg.encode(values, padding=False, strict=True)"
  reason: scaling=True is cantools' default for Message.encode.
- id: 0bdc1da34153
  module: codec
  change: "encode_data: spec.msg.encode(values, scaling=True, strict=True)"
  reason: padding=False is cantools' default for Message.encode.
- id: 90a834014f74
  module: codec
  change: "encode_data: spec.msg.encode(values, scaling=True, padding=False, )"
  reason: strict=True is cantools' default for Message.encode.
- id: ac12e90fbb8f
  module: codec
  change: "_MessageSpec: if s.name not in E2E_SIGNALS and s.minimum is not None or s.maximum is not None"
  reason: >-
    Adds COUNTER and CHECKSUM to the range checks (a DBC range has both ends or neither): a 4-bit counter
    and an 8-bit checksum always lie in their [0|15] and [0|255], so no frame is judged differently.
- id: d80efcb64053
  module: toyota_checksum
  change: "checksum_ok: toyota_checksum(frame_id, data, )"
  reason: "Without a length toyota_checksum uses len(data), which is the n passed: the same sum."
- id: b0f8ac597691
  module: toyota_checksum
  change: "checksum_ok: toyota_checksum(frame_id, data, None)"
  reason: "length None means len(data), which is the n passed: the same sum."
- id: ab652bb093ed
  module: toyota_tx
  change: "__init__: self._counter_mod = (cnt[2] + 1) if cnt is not None else 1"
  reason: >-
    For a message without a COUNTER the packer ignores the extra COUNTER key, and the counter advances
    modulo 1, so it stays 0: the same frames.
- id: fe0ec46ce566
  module: toyota_tx
  change: "__init__: self._cache_for: object = \"\""
  reason: A sentinel no MappingProxyType is, like None; the first constant signal set replaces it either way.
- id: 661f4958a079
  module: toyota_tx
  change: "__init__: self._cache: dict[int, bytes] = None"
  reason: >-
    The cache is read only after a constant signal set has been seen, which replaces it with a new dict first.
- id: 8c5291068bad
  module: toyota_tx
  change: "__init__: self._length = None"
  reason: "The packed frame has the layout's length, and toyota_checksum with no length uses len(data): the same sum."
- id: c3db1bf0c2d9
  module: toyota_tx
  change: "_pack: toyota_checksum(self.frame_id, data, None)"
  reason: "As above: len(data) is the layout's length."
- id: 1829f39f7e1c
  module: toyota_tx
  change: "_pack: toyota_checksum(self.frame_id, data, )"
  reason: "As above: len(data) is the layout's length."
- id: 212947ffb052
  module: toyota_tx
  change: "frame: can.Message(..., check=None)"
  reason: python-can tests check for truth; None and False both skip the validation.
- id: b9e387d49afe
  module: toyota_tx
  change: "frame: can.Message(..., is_extended_id=False, )"
  reason: python-can's default for check is False.
- id: cae65f1c3e77
  module: toyota_tx
  change: "frame: can.Message(..., check=True)"
  reason: The frames are valid standard frames of at most 8 bytes, so python-can's validation passes and changes nothing.
- id: 07c06b90d4eb
  module: toyota_tx
  change: "frame: if type(None) is MappingProxyType"
  reason: "Every frame is packed anew instead of from the per-counter cache: the same bytes, only slower."
- id: 1200801dffde
  module: toyota_tx
  change: "frame: if type(signals) is not MappingProxyType"
  reason: >-
    Plain dicts take the cache path (each a new object, so the cache restarts) and constant sets are packed
    anew: the same bytes for the same signals and counter.
- id: 18d81e32bc53
  module: toyota_tx
  change: "frame: data = None"
  reason: "The cache is never hit, so each frame is packed anew: the same bytes, only slower."
- id: f846bff68f36
  module: toyota_tx
  change: "frame: data = self._cache.get(None)"
  reason: "As above: the lookup misses and the frame is packed anew with the current counter."
- id: f8f362fd16e8
  module: controller
  change: "_elementwise: np.asarray(gap, dtype=None)"
  reason: >-
    np.frompyfunc hands every element to fs_law as a Python object: a float32 or int array element becomes
    the same Python number as its float64 conversion, so the law computes the same double-precision result.
    Only non-numeric grids (strings, None) would differ, and those are not inputs of the law.
- id: 6c8868293c4b
  module: controller
  change: "_elementwise: np.asarray(gap, )"
  reason: Same as dtype=None above (the default dtype).
- id: 7999b66f0eb0
  module: controller
  change: "_elementwise: np.asarray(rel_speed, dtype=None)"
  reason: "As for gap above: frompyfunc passes each element as the same Python number either way."
- id: 2ddbed65d47a
  module: controller
  change: "_elementwise: np.asarray(rel_speed, )"
  reason: As for gap above.
- id: bd9cd0da1905
  module: controller
  change: "_elementwise: np.asarray(ego_speed, dtype=None)"
  reason: As for gap above.
- id: 0f0f09f39138
  module: controller
  change: "_elementwise: np.asarray(ego_speed, )"
  reason: As for gap above.
- id: 5e3b9b96bddc
  module: controller
  change: "_elementwise: np.asarray(v, dtype=float).reshape(None)"
  reason: >-
    frompyfunc's outputs already have the broadcast shape (a 0-d input gives a scalar, which asarray makes
    0-d), so the reshape is a no-op and ndarray.reshape(None) is one too.
- id: 53b94b44fb98
  module: controller
  change: "_elementwise: np.asarray(region, dtype=np.int8).reshape(None)"
  reason: As above, for the region array.
- id: 9b173e706448
  module: controller
  change: "_elementwise: np.asarray(v, dtype=float).reshape(args[1].shape)"
  reason: np.broadcast_arrays gives every argument the same shape, so args[1].shape is args[0].shape.
- id: 573a293119ff
  module: controller
  change: "_elementwise: np.asarray(region, dtype=np.int8).reshape(args[1].shape)"
  reason: As above, for the region array.
- id: f1f00c0cef31
  module: controller
  change: "controller_from_mapping: key=f\"{where}.{exc.key}\" if (exc.key) or True else where"
  reason: >-
    Every ParameterError that FollowerStopperParams and FallbackParams raise names its key (each raise passes
    key=...), so the condition is always true and the `else where` branch is a guard that never runs.
- id: 74e91d54f91e
  module: controller
  change: "controller_from_mapping: known_fb - {\"XXnameXX\"}"
  reason: >-
    The name is then passed to FallbackParams too; this branch runs only for name == "fallback_brake",
    which is FallbackParams' default name, so the parameters are the same.
- id: 8e850f55b5af
  module: controller
  change: "controller_from_mapping: known_fb - {\"NAME\"}"
  reason: As above.
- id: 70e5302bea6b
  module: controller
  change: "fallback_law: return v if v >= 0.0 else 0.0"
  reason: >-
    Differs only at v == 0.0, where both branches return 0.0 (v = ego - offset with offset > 0 is never
    -0.0).
- id: 67b2e1536397
  module: controller
  change: "fs_law: v = v_lead if v_lead >= 0.0 else 0.0"
  reason: >-
    Differs only at v_lead == 0.0 (or -0.0), where both give a speed of zero (-0.0 == 0.0; the command
    v * (gap - x1) / (x2 - x1) is then a zero of either sign, and the DBC encodes both as raw 0).
- id: 1c10d22d370c
  module: controller
  change: "fs_law: if v >= r"
  reason: Differs only at v == r, where the branch sets v = r.
- id: fd585e21c405
  module: controller
  change: "fs_law: vr = rel_speed if rel_speed <= 0.0 else 0.0"
  reason: >-
    Differs only at rel_speed == 0.0 (or -0.0), where vr is a zero either way and vr * vr is 0.0.
- id: a6e8cbca366f
  module: controller
  change: "modified: cls(name=\"modified_followerstopper\")"
  reason: MODIFIED_H is the dataclass's default h, so dropping the argument builds the same parameters.
- id: 3f86b4949312
  module: controller
  change: "modified: cls(h=MODIFIED_H, )"
  reason: "\"modified_followerstopper\" is the dataclass's default name: the same parameters."
- id: 35fcf0443f76
  module: vehicle
  change: "ego_accel: a = p.u_min if a <= p.u_min else ..."
  reason: Differs only at a == u_min, where both branches give u_min.
- id: b200274deb5d
  module: vehicle
  change: "ego_accel: (p.u_max if a >= p.u_max else a)"
  reason: Differs only at a == u_max, where both branches give u_max.
- id: 5571c244981f
  module: vehicle
  change: "ego_accel: return a if a >= 0.0 else 0.0"
  reason: >-
    Differs only at a == 0.0 (or -0.0), where both return a zero (-0.0 == 0.0; v + a * dt is the same
    speed).
- id: 94c1cde9df80
  module: vehicle
  change: "ego_accel: v_ego = np.asarray(v_ego, dtype=None)"
  reason: >-
    v_ego is only compared with 0 and subtracted from v_cmd, which is a float64 array (asarray(v_cmd,
    dtype=float)); an int or float32 v_ego promotes to float64 in the subtraction, so the values and the
    float64 result are the same.
- id: 136924ca2a1f
  module: vehicle
  change: "ego_accel: v_ego = np.asarray(v_ego, )"
  reason: Same as dtype=None above (the default dtype).
- id: 781975078571
  module: vehicle
  change: "ego_accel: np.asarray(v_cmd, dtype=None) - v_ego"
  reason: >-
    v_ego is already a float64 array, so an int or float32 v_cmd promotes to float64 in the subtraction:
    the same values and dtype.
- id: d035f8712500
  module: vehicle
  change: "ego_accel: np.asarray(v_cmd, ) - v_ego"
  reason: Same as dtype=None above.
- id: a777feca5736
  module: vehicle
  change: "integrate_speed: return v_next if v_next >= 0.0 else 0.0"
  reason: Differs only at v_next == 0.0 (or -0.0), where both return a zero speed (-0.0 == 0.0).
- id: ed18db638090
  module: vehicle
  change: "lead_accel: model: Model = \"XXcorrectedXX\""
  reason: >-
    The body tests only model == "literal"; any other default string takes the corrected branches, as
    "corrected" does.
- id: 50ab0351e923
  module: vehicle
  change: "lead_accel: model: Model = \"CORRECTED\""
  reason: As above.
- id: 18d9ea1f98cc
  module: vehicle
  change: "lead_accel: return d if d >= 0.0 else 0.0"
  reason: Differs only at d == 0.0 (or -0.0), where both return a zero acceleration.
- id: 9e9f473e8d68
  module: vehicle
  change: "lead_accel: v_lead = np.asarray(v_lead, dtype=None)"
  reason: >-
    v_lead is only compared with 0 (the mask); the result's values and dtype come from d, which is still
    a float64 array.
- id: 770a41edfd14
  module: vehicle
  change: "lead_accel: v_lead = np.asarray(v_lead, )"
  reason: As above.
- id: 970214779e9f
  module: vehicle
  change: "lead_speed: model: Model = \"XXcorrectedXX\""
  reason: The body tests only model == "literal"; any other default string is the corrected clamp.
- id: df8cb317ef01
  module: vehicle
  change: "lead_speed: model: Model = \"CORRECTED\""
  reason: As above.
- id: 008246416a99
  module: vehicle
  change: "lead_speed: return v_lead if v_lead >= 0.0 else 0.0"
  reason: Differs only at v_lead == 0.0 (or -0.0), where both return a zero speed.
- id: 4c3f73ca8863
  module: actuator
  change: "hold_at_standstill: 0.0 if (v <= 0.0 and a <= 0.0) else a"
  reason: Differs only at a == 0.0 (or -0.0), where both return a zero acceleration.
- id: f96795c3a97a
  module: actuator
  change: "rise_limited_request: return rise if a >= rise else a"
  reason: Differs only at a == rise, where both branches return the same number.
- id: 27fd5b5c3583
  module: actuator
  change: "rise_limited_request: a = req if req >= u_min else u_min"
  reason: Differs only at req == u_min, where both branches give u_min.
- id: fe1d189092d3
  module: actuator
  change: "rise_limited_request: if a >= u_max"
  reason: Differs only at a == u_max, where the branch sets a = u_max.
- id: 375fc5fe5685
  module: table
  change: '_describe: start.decode("UTF-8")'
  reason: >-
    Python's codec names are case-insensitive: "UTF-8" is the same codec as "utf-8".
- id: 646984062683
  module: table
  change: 'find_shipped_table: np.load(path, allow_pickle=None)'
  reason: >-
    numpy tests allow_pickle for truth: None refuses pickles as False does.
- id: 4377f6f40717
  module: table
  change: 'find_shipped_table: np.load(path, )'
  reason: >-
    allow_pickle=False is np.load's default: the same refusal of pickles.
- id: f5d5583cd635
  module: table
  change: 'find_shipped_table: table_actuator(meta, None)'
  reason: >-
    The source only names the file in a TableError, which this loop catches and skips: the same result.
- id: 5cda0601baf1
  module: table
  change: 'find_shipped_table: table_actuator(meta, )'
  reason: >-
    As above: the default source appears only in an error the loop swallows.
- id: 4048507a9510
  module: table
  change: 'find_shipped_table: table_actuator(meta, str(None))'
  reason: >-
    As above: the source appears only in an error the loop swallows.
- id: e1f803209933
  module: table
  change: 'find_shipped_table: default_table_path(None).parent'
  reason: >-
    Only the folder of the path is used, and every name gives the same folder (fs_ecu/tables).
- id: dcc4bdcfa1e3
  module: table
  change: 'find_shipped_table: default_table_path("XXxXX").parent'
  reason: >-
    As above: the same folder.
- id: a4a8f405ba30
  module: table
  change: 'find_shipped_table: default_table_path("X").parent'
  reason: >-
    As above: the same folder.
- id: 7867e60619d9
  module: table
  change: 'multilinear: shape = pts[1].shape'
  reason: >-
    np.broadcast_arrays gives every coordinate the same shape.
- id: 4d51af9a96d3
  module: table
  change: 'multilinear: np.clip(searchsorted(...) - 1, None, n - 2)'
  reason: >-
    The index is -1 only for x below the axis's first point, and such a point is off the grid: its value is overwritten with NaN.
- id: d10e8047b8b2
  module: table
  change: 'multilinear: np.searchsorted(axis, x, ) (side left)'
  reason: >-
    They differ only for x exactly on a grid point, where side left takes the cell below with t = 1.0 and side right the cell above with t = 0.0: the weights are exactly 0 and 1, the same value.
- id: f11c4872e415
  module: table
  change: 'multilinear: np.clip(t, None, 1.0)'
  reason: >-
    t < 0 only for x below the axis (the index clipped to 0): off the grid, NaN either way.
- id: 0caf6a8ffd78
  module: table
  change: 'multilinear: np.clip(t, 0.0, None)'
  reason: >-
    t > 1 only for x above the axis (the index clipped to n - 2): off the grid, NaN either way.
- id: 8ffa3092f480
  module: table
  change: 'multilinear: np.clip(t, 0.0, 2.0)'
  reason: >-
    As above: t > 1 only off the grid.
- id: 0e2a49d6b6bc
  module: table
  change: 'multilinear: np.zeros(shape, None)'
  reason: >-
    dtype None is float64, numpy's default: the same array.
- id: e47979b068f6
  module: table
  change: 'multilinear: np.zeros(shape, )'
  reason: >-
    As above.
- id: 9a376b0b8bb4
  module: table
  change: 'multilinear: np.ones(shape, None)'
  reason: >-
    dtype None is float64: the same array.
- id: b4a130455820
  module: table
  change: 'multilinear: np.ones(shape, )'
  reason: >-
    As above.
- id: 56516350fa21
  module: table
  change: 'multilinear: np.asarray(x, None) for the points'
  reason: >-
    A point of ints or float32 is compared with float64 axes and enters t = (x - axis[i]) / (...) with float64 arrays: the same float64 values.
- id: 263c31a89c8f
  module: table
  change: 'multilinear: np.asarray(x, ) for the points'
  reason: >-
    As above.
- id: b9acae378f68
  module: table
  change: 'multilinear: out[~inside] = None'
  reason: >-
    numpy stores None into a float array as NaN: the same output.
- id: f351abcdd745
  module: table
  change: '__post_init__: self.value.astype(None)'
  reason: >-
    astype(None) is astype(float64): the same plain-Python copy.
- id: 5b62a0c476dd
  module: table
  change: '_validate: axis.astype(None)'
  reason: >-
    astype(None) is astype(float64): the same axis.
- id: e2d9d87a23a4
  module: table
  change: '_validate_dimension: block.get(k, None)'
  reason: >-
    _validate has already read the block through ActuatorParams.from_mapping, which refuses one without all three keys: the default is never taken.
- id: 3a150034b548
  module: table
  change: '_validate_dimension: block.get(k, )'
  reason: >-
    As above: every key is present.
- id: 4efc40fd503f
  module: table
  change: '_validate_dimension: block.get(k, 1.0)'
  reason: >-
    As above: every key is present.
- id: 596836653da5
  module: table
  change: 'from_config: np.asarray(gap, None)'
  reason: >-
    _validate converts every axis to float64 (and refuses non-finite or non-increasing ones): the same table.
- id: 036a4f04099e
  module: table
  change: 'from_config: np.asarray(gap, )'
  reason: >-
    As above.
- id: 879dff4c7e30
  module: table
  change: 'from_config: np.asarray(rel_speed, None)'
  reason: >-
    As above.
- id: b317ec108b2b
  module: table
  change: 'from_config: np.asarray(rel_speed, )'
  reason: >-
    As above.
- id: 09d7ecda3e4a
  module: table
  change: 'from_config: np.asarray(ego_speed, None)'
  reason: >-
    As above.
- id: b99bb91ebc66
  module: table
  change: 'from_config: np.asarray(ego_speed, )'
  reason: >-
    As above.
- id: 4bf4a3ff881c
  module: table
  change: 'from_config: np.asarray(ego_accel, None)'
  reason: >-
    As above: the fourth axis is converted by _validate too.
- id: 4ef20fe0c3ad
  module: table
  change: 'from_config: np.asarray(ego_accel, )'
  reason: >-
    As above.
- id: 66a3388867a2
  module: table
  change: 'interpolate: clamp_query(np.asarray(gap, ), ...)'
  reason: >-
    np.minimum with a float64 edge gives float64, and multilinear converts its points to float64: the same values.
- id: 32c6f812b093
  module: table
  change: 'interpolate: clamp_query(np.asarray(gap, None), ...)'
  reason: >-
    As above.
- id: 9a46f3aa3f54
  module: table
  change: 'interpolate: clamp_query(..., np.asarray(rel_speed, None))'
  reason: >-
    As above, for the relative speed.
- id: e7fdeeb96c1d
  module: table
  change: 'interpolate: clamp_query(..., np.asarray(rel_speed, ))'
  reason: >-
    As above.
- id: f3b5d84614cf
  module: table
  change: 'load: np.load(path, allow_pickle=None)'
  reason: >-
    numpy tests allow_pickle for truth: None refuses pickles as False does.
- id: 6e427da1aada
  module: table
  change: 'load: np.load(path, )'
  reason: >-
    allow_pickle=False is np.load's default.
- id: fc3e612b1fd8
  module: table
  change: 'load: meta_raw.item() if (meta_raw.ndim == 0) and False else meta_raw'
  reason: >-
    str() of a 0-d string array is its item, so a 0-d meta reads the same; other shapes take str(meta_raw) in both.
- id: dade3f7758d1
  module: controls
  change: '__init__: getattr(None, "r", self.fallback.r)'
  reason: >-
    config.fallback() takes its r from the controller (EcuConfig.fallback), so the default is the controller's own r: the same set speed.
- id: 223c0399c3c7
  module: controls
  change: '__init__: getattr(config.controller, "XXrXX", self.fallback.r)'
  reason: >-
    As above: the fallback's r is the controller's r.
- id: c9b773724347
  module: controls
  change: '__init__: getattr(config.controller, "R", self.fallback.r)'
  reason: >-
    As above: the fallback's r is the controller's r.
- id: 47410087cf13
  module: controls
  change: '__init__: getattr(config.controller, "r", None)'
  reason: >-
    Both controller types (FollowerStopperParams, FallbackParams) have r, so the default is never taken.
- id: 4efc63ed2e4a
  module: controls
  change: '__init__: getattr(config.controller, "r", )'
  reason: >-
    As above: the attribute always exists.
- id: f1a8eb34488a
  module: controls
  change: 'step: self._good = None (on engaging)'
  reason: >-
    The next cycle is in ACTIVE, whose branch sets _good = 0 before any read; SHUTDOWN never reads it.
- id: 37614832f361
  module: controls
  change: 'step: self._good = 1 (on engaging)'
  reason: >-
    As above: ACTIVE resets the count before it is read again.
- id: 2785518b18ab
  module: controls
  change: 'step: guard.known = None'
  reason: >-
    The guard and the certified rule test known only for truth (if known / known or ...): None is False.
- id: 9a4fea281ea3
  module: controls
  change: 'step: may_engage = None'
  reason: >-
    It stays None only on a cycle with input faults, where it is tested for truth and passed to _inhibit_reason, which tests it for truth after the input faults: None is False.
- id: c468aa9743e7
  module: controls
  change: 'step: ok = None'
  reason: >-
    ok is only tested for truth (if not ok): None is False.
- id: 1e0585ef8b23
  module: controls
  change: 'step: fallback_brake(None, rel, ego, self.controller)'
  reason: >-
    The fallback law reads only the ego speed; with a float speed it takes the scalar path and never sees gap, and with a non-float one a None gap broadcasts as a 0-d NaN to the same shape as the scalar CarState gap.
- id: fe014614e3d5
  module: controls
  change: 'step: fallback_brake(gap, None, ego, self.controller)'
  reason: >-
    As above, for the relative speed.
- id: c9be4e65ae21
  module: controls
  change: 'step: fallback_brake(None, rel, ego, self.fallback)[0]'
  reason: >-
    As above: the fallback reads only the ego speed.
- id: c912750396ba
  module: controls
  change: 'step: fallback_brake(gap, None, ego, self.fallback)[0]'
  reason: >-
    As above.
- id: 9b718940adb5
  module: controls
  change: 'step: if not (dt > 0.0): dt = 0.0'
  reason: >-
    Differs only at dt == 0.0, which it sets to 0.0.
- id: 43c1f204d235
  module: fs_ecu_vehicle
  change: 'saturate_guard_value: hi if v > hi'
  reason: >-
    Differs only at v == hi, where both branches give hi.
- id: 210ddd001240
  module: fs_ecu_vehicle
  change: 'saturate_guard_value: lo if v < lo'
  reason: >-
    Differs only at v == lo, where both branches give lo.
- id: ba8bad2cb3ea
  module: fs_ecu_vehicle
  change: 'status_signals: lo if v < lo'
  reason: >-
    Differs only at v == lo, where both branches give lo.
- id: ad4bab43ca46
  module: fs_ecu_vehicle
  change: 'status_signals: hi if v > hi'
  reason: >-
    Differs only at v == hi, where both branches give hi.
- id: 407298aaa716
  module: fs_ecu_vehicle
  change: '__init__: FsCodec(tx=TX, ...) without rx=RX'
  reason: >-
    FsCodec's default rx is (EGO_SPEED, RADAR_LEAD), which is RX in the same order: the same receive states.
- id: 4c0811c7641d
  module: fs_ecu_vehicle
  change: '__init__: FsCodec(rx=RX, ...) without tx=TX'
  reason: >-
    FsCodec's default tx is (CRUISE_CMD, ECU_STATUS), which is TX: the same transmit specs.
- id: e89c9cff9a91
  module: fs_ecu_vehicle
  change: '__init__: getattr(None, "r", config.fallback().r)'
  reason: >-
    config.fallback() takes its r from the controller (EcuConfig.fallback): the same r.
- id: 0c7f14d5ed34
  module: fs_ecu_vehicle
  change: '__init__: getattr(config.controller, "XXrXX", config.fallback().r)'
  reason: >-
    As above: the fallback's r is the controller's r.
- id: a2df93ed1fd9
  module: fs_ecu_vehicle
  change: '__init__: getattr(config.controller, "R", config.fallback().r)'
  reason: >-
    As above: the fallback's r is the controller's r.
- id: 1e4208bc7fde
  module: fs_ecu_vehicle
  change: '__init__: getattr(config.controller, "r", None)'
  reason: >-
    Both controller types have r, so the default is never taken.
- id: 4b866135210e
  module: fs_ecu_vehicle
  change: '__init__: getattr(config.controller, "r", )'
  reason: >-
    As above: the attribute always exists.
- id: 2705d5d86040
  module: fs_ecu_vehicle
  change: 'request_on_grid: np.asarray(ego_accel(...), None)'
  reason: >-
    ego_accel on arrays returns a float64 array (np.clip of float64 differences): dtype None keeps it float64.
- id: 2b47cae0da25
  module: fs_ecu_vehicle
  change: 'request_on_grid: np.asarray(ego_accel(...), )'
  reason: >-
    As above.
- id: 3ab959820870
  module: fs_ecu_vehicle
  change: 'request_on_grid: m["ENGAGED"][i] >= 0.5'
  reason: >-
    CRUISE_CMD.ENGAGED is a 1-bit signal: decoded values are 0 or 1, never 0.5, where the two differ.
- id: d29a8e0eadf8
  module: toyota_accel
  change: '__init__: self.allowed = None'
  reason: >-
    allowed is only ever tested for truth (command, observe's callers, the HUD's BARRIERS): None is False.
- id: 913953237194
  module: toyota_accel
  change: 'observe: self.allowed = None'
  reason: >-
    As above: None is False wherever allowed is read.
- id: 5ce4907314d2
  module: toyota_accel
  change: '__init__: self._cruise_prev = None'
  reason: >-
    Read only as `not self._cruise_prev`: None is False.
- id: fa9c1df807c1
  module: toyota_accel
  change: '__init__: self._brake_prev = None'
  reason: >-
    Read only as `not self._brake_prev`: None is False.
- id: c90defd5a31a
  module: toyota_accel
  change: 'observe: self.cancelling = None'
  reason: >-
    cancelling is only tested for truth (the zero reason, CANCEL_REQ, the HUD's beep): None is False.
- id: fac2be188ad9
  module: toyota_accel
  change: 'command: lim.rise_jerk * (dt if dt >= 0.0 else 0.0)'
  reason: >-
    Differs only at dt == 0.0, where both give a rise step of 0.
- id: 5ac39b36b3bc
  module: toyota_accel
  change: 'command: if a <= PANDA_ACCEL_MIN'
  reason: >-
    Differs only at a == PANDA_ACCEL_MIN, which the branch sets to the same value.
- id: 02ee275ae815
  module: toyota_accel
  change: 'command: elif a >= PANDA_ACCEL_MAX'
  reason: >-
    Differs only at a == PANDA_ACCEL_MAX, which the branch sets to the same value.
- id: a719fe3ccff2
  module: toyota_accel
  change: "command: a = None (below panda's minimum)"
  reason: >-
    Unreachable: a comes from rise_limited_request, clipped to u_min, and AccelLimits refuses a u_min below PANDA_ACCEL_MIN; the clamp is a last line that validated limits never reach.
- id: eb9a3ca1e9f7
  module: toyota_accel
  change: "command: a = None (above panda's maximum)"
  reason: >-
    Unreachable: a is at most u_max, and AccelLimits refuses a u_max above PANDA_ACCEL_MAX.
- id: 6f91cfdd7267
  module: toyota
  change: 'ToyotaRav4Tss2Interface.receive: self.rx.receive(None, now)'
  reason: >-
    Never runs: __init__ binds self.receive = self.rx.receive on every instance, which shadows the class's method (the frame path calls the receiver directly).
- id: de7a802e9965
  module: toyota
  change: 'ToyotaRav4Tss2Interface.receive: self.rx.receive(msg, None)'
  reason: >-
    As above: the method is shadowed on every instance.
- id: b3a0c314062e
  module: toyota
  change: 'ToyotaRav4Tss2Interface.receive: self.rx.receive(now)'
  reason: >-
    As above.
- id: 558979246c30
  module: toyota
  change: 'ToyotaRav4Tss2Interface.receive: self.rx.receive(msg, )'
  reason: >-
    As above.
- id: 65a25a04d0bd
  module: toyota
  change: "ToyotaReceiver.__init__: self.track_lat = [1.0] * N_TRACKS"
  reason: >-
    A slot's lateral distance is read only for a usable track, and a track is usable only after an accepted
    frame of its own, which writes the slot's LAT_DIST first (a rejected frame writes nothing and sets no
    receive time): the start value is never read.
- id: ebfa4047ad8b
  module: toyota
  change: "ToyotaReceiver.__init__: self.track_rel = [1.0] * N_TRACKS"
  reason: >-
    As above: select_lead reads REL_SPEED only of the selected (usable) slot, written by that slot's
    accepted frame.
- id: aac96e71bd29
  module: toyota
  change: "ToyotaReceiver.__init__: self.track_valid = [True] * N_TRACKS"
  reason: >-
    As above: usable also needs the slot's last valid time, set only by an accepted frame, which writes
    the slot's VALID first.
- id: a4bdfc4a904b
  module: toyota
  change: "ToyotaReceiver.__init__: slot.get(fid, None)"
  reason: >-
    The default is the slot of an ID that is not a track; receive() reads the slot only for tracks (kind
    0), which all have their own slot.
- id: dac5927268d9
  module: toyota
  change: "ToyotaReceiver.__init__: slot.get(fid, )"
  reason: As above (the default becomes None, never read).
- id: 79adf9dd357e
  module: toyota
  change: "ToyotaReceiver.__init__: slot.get(fid, +1)"
  reason: As above.
- id: b04f13f860db
  module: toyota
  change: "ToyotaReceiver.__init__: slot.get(fid, -2)"
  reason: As above.
- id: 99ea290df71b
  module: toyota
  change: "ToyotaReceiver.__init__: checksum_base(fid, lay.length) if lay.has_checksum else -2"
  reason: >-
    The value for a message without CHECKSUM is only tested by receive()'s `ck_base >= 0`: -2 fails it
    as -1 does.
- id: a6e16665f4c1
  module: toyota
  change: "ToyotaReceiver.__init__: self._scan_new = None"
  reason: "The flag is only tested for truth (`if not self._scan_new`): None and False read the same."
- id: e2bc40185e16
  module: toyota
  change: "ToyotaReceiver.__init__: self._scan_new = True"
  reason: >-
    Differs only for a select_lead before the first track frame (a track frame sets the flag itself).
    That selection has no usable slot (no slot has a valid time): step_one returns -1 and leaves the
    selector as it starts (no lead, no challenger, no switch), and select_lead returns (False, inf, 0.0),
    the value it returns without selecting.
- id: 7a6052e05373
  module: toyota
  change: "ToyotaReceiver.__init__: self.cruise_state = None"
  reason: >-
    CRUISE_STATE is read only by ACC_CONTROL's decision. Before the first PCM_CRUISE frame CRUISE_ACTIVE
    is False, so panda's controls_allowed is off and the decision stops at "cancel" or "not_allowed",
    ahead of the cruise_state test; RELEASE_STANDSTILL compares it with 7 only (None, 0 and 1 all give 1).
- id: 850ee7f5bb98
  module: toyota
  change: "ToyotaReceiver.__init__: self.cruise_state = 1"
  reason: As above.
- id: 56221433f044
  module: toyota
  change: "ToyotaReceiver.__init__: self.acc_faulted = None"
  reason: >-
    ACC_FAULTED is read by fault_reason only once the inputs are OK, i.e. PCM_CRUISE_2 fresh, so after an
    accepted PCM_CRUISE_2 frame has written it; ToyotaAccel.command reaches its acc_faulted test only with
    no fault reason, which needs the same. Before that both see "inputs". None is falsy like False besides.
- id: 945b5b2f3c8f
  module: toyota
  change: "ToyotaReceiver.__init__: self.acc_faulted = True"
  reason: As above.
- id: 458c35c143ee
  module: toyota
  change: "ToyotaReceiver.receive: self.cruise_active = v[0] > 0.5"
  reason: >-
    CRUISE_ACTIVE is a 1-bit signal with scale 1 (opendbc's layout): the value is 0 or 1, never 0.5.
- id: 5b2a130f3a2f
  module: toyota
  change: "ToyotaReceiver.receive: self.gas_released = v[1] > 0.5"
  reason: GAS_RELEASED is a 1-bit signal (0 or 1), never 0.5.
- id: 59a357639a1d
  module: toyota
  change: "ToyotaReceiver.receive: self.main_on = v[0] > 0.5"
  reason: MAIN_ON is a 1-bit signal (0 or 1), never 0.5.
- id: 99ae1541e353
  module: toyota
  change: "ToyotaReceiver.receive: self.acc_faulted = v[1] > 0.5"
  reason: ACC_FAULTED is a 1-bit signal (0 or 1), never 0.5.
- id: d5ac1e4c30ff
  module: toyota
  change: "ToyotaReceiver.receive: self.brake_pressed = v[0] > 0.5"
  reason: BRAKE_PRESSED is a 1-bit signal (0 or 1), never 0.5.
- id: ac19aebd3466
  module: toyota
  change: "ToyotaReceiver.receive: valid = vflag > 0.5 and dist < NO_TARGET_M"
  reason: A track's VALID is a 1-bit signal (0 or 1), never 0.5.
- id: 4f64cb25e1ce
  module: toyota
  change: "ToyotaReceiver.receive: dist <= MIN_TRACK_DIST_M"
  reason: >-
    Differs only at LONG_DIST == 0.5 m, which the signal cannot carry: its scale is 0.04 m (12 raw is
    0.48 m, 13 raw 0.52 m).
- id: c14868b77fea
  module: toyota
  change: "ToyotaReceiver.receive: if ck_base > 0 and ..."
  reason: >-
    Differs only at ck_base == 0. A message without CHECKSUM has -1; every received message with one has a
    base (ID bytes + length) between 106 and 220, never 0.
- id: f5d34d97e150
  module: toyota
  change: "ToyotaReceiver.receive: if ck_base >= 1 and ..."
  reason: As above.
- id: bf6868e25765
  module: toyota
  change: "ToyotaReceiver.select_lead: self._scan_new = None"
  reason: The flag is only tested for truth (`if not self._scan_new`); None and False read the same.
- id: 6db2e14e4934
  module: toyota
  change: "ToyotaRav4Tss2Interface.__init__: if abs(period - CMD_PERIOD_S) >= 0.05 * CMD_PERIOD_S"
  reason: >-
    Differs only where period is exactly 0.03 +- 0.0015. Within a factor of 2 of 0.03 the subtraction is
    exact (Sterbenz), and neither 0.0315 nor 0.0285 is a double (the nearest are off by an ulp), so no
    cmd_rate_hz gives equality; outside that range the difference is far from 0.0015.
- id: a39f00480014
  module: toyota
  change: "ToyotaRav4Tss2Interface.__init__: self._now = None"
  reason: >-
    _now is read only by command_signals, and the node calls car_state (which sets it) before every
    command frame but the shutdown one. A shutdown before the first cycle sends the first command: dt is 0
    whatever _now is (no previous command), controls are not allowed, and no command follows it.
- id: 4ffd096fdd24
  module: toyota
  change: "ToyotaRav4Tss2Interface.__init__: self._now = 1.0"
  reason: As above.
- id: aea7e766ffe9
  module: toyota
  change: "ToyotaRav4Tss2Interface.__init__: self._lead_valid = None"
  reason: >-
    Read only by command_signals as `self._lead_valid or ...`: None and False read the same (and car_state
    sets it before every command frame but a shutdown one, as above).
- id: 5a8b8503f1bc
  module: toyota
  change: "ToyotaRav4Tss2Interface.__init__: self._lead_valid = True"
  reason: >-
    car_state sets it before every command frame but the shutdown one; a shutdown before the first cycle
    has received no frame (the node drains the bus in service()), so SPEED is still 0 and MINI_CAR is 1
    from the low-speed rule anyway.
- id: 9d9e11c38a32
  module: toyota
  change: "ToyotaRav4Tss2Interface.car_state: self._inputs_ok = self._checked_ok = None"
  reason: >-
    Both are only tested for truth (fault_reason's `not`, ToyotaAccel.command's `not inputs_ok`); None and
    False read the same, and fault_reason sets _checked_ok back to True.
- id: 913bead4f538
  module: toyota
  change: "ToyotaRav4Tss2Interface.command_signals: self.accel.command(cc, None, dt, ...)"
  reason: >-
    ToyotaAccel.command takes `now` but does not read it (the rise limit uses dt).
- id: 77ca63516776
  module: toyota
  change: "ToyotaRav4Tss2Interface.command_signals: acc_faulted=None"
  reason: >-
    Whenever the receiver's ACC_FAULTED is set, fault_reason is not None ("inputs" or "acc_faulted"), so
    ToyotaAccel.command cancels (controls allowed) or finds controls not allowed, both ahead of its
    acc_faulted test; otherwise None reads as False.
- id: a8e2a2f03bf0
  module: toyota
  change: "ToyotaRav4Tss2Interface.command_signals: rx.speed_kph * KPH <= LOW_SPEED_LEAD_MPS"
  reason: >-
    Differs only at exactly 12 m/s, which no SPEED value gives: its 0.01 km/h steps give 11.99722... at
    43.19 km/h and 12.000000000000002 at 43.20 km/h.
- id: 4b5be89ff03d
  module: toyota
  change: "request_on_grid: engaged &= k1 & (active >= 0.5) & (gas_released > 0.5)"
  reason: >-
    CRUISE_ACTIVE is a 1-bit signal: the decoded log holds 0 or 1, never 0.5.
- id: 43ed40206b1e
  module: toyota
  change: "request_on_grid: engaged &= k1 & (active > 0.5) & (gas_released >= 0.5)"
  reason: "GAS_RELEASED is a 1-bit signal: the decoded log holds 0 or 1, never 0.5."
- id: bd8a529e593d
  module: guard
  change: "fast_lookup: (a.size - 2) / float(a[-1] - a[0]) as an axis' inverse spacing"
  reason: >-
    The index estimate (x - x0) (n - 2) / span is below the true (x - x0) (n - 1) / span by
    (x - x0) / span <= 1, so int() of it is at most one cell low, and _cell's one-step correction
    (x < pts[i] / x >= pts[i + 1]) moves it to the bisection's index: the same cell, the same value.
    With n = 2 the inverse is 0 and the estimate 0, the only cell.
- id: 60bb0467d1f4
  module: guard
  change: "fast_lookup.lookup: if clamp_gap and gap >= g1"
  reason: Differs only at gap == g1, where the clamp sets gap to g1 itself.
- id: cf8750b25896
  module: guard
  change: "fast_lookup.lookup: if clamp_rel and rel >= r1"
  reason: Differs only at rel == r1, where the clamp sets rel to r1 itself.
- id: 53ecc30b9231
  module: guard
  change: "fast_lookup: np.allclose(d, d.mean(), atol=0.0) (numpy's default rtol 1e-5)"
  reason: >-
    An axis taken as uniform under rtol 1e-5 has every spacing within 1e-5 of their mean, so the
    index estimate is off by less than n * 1e-5 cells (far below one for any grid the project
    builds), and _cell's one-step correction makes the index, and so the value, value_at's.
- id: e765abaa0a97
  module: guard
  change: "fast_lookup: np.allclose(d, d.mean(), rtol=1e-9) (numpy's default atol 1e-8)"
  reason: >-
    Spacings within 1e-8 m (or m/s) of their mean put the estimate off by a negligible fraction of a
    cell, corrected by _cell's one-step check as above: the same index and value.
- id: 30860a31e9cd
  module: guard
  change: "fast_lookup (non-uniform 4-D): nan if (acc != acc) and False else table.value_at(...)"
  reason: >-
    value_at itself returns NaN for a NaN acceleration (its range check lo <= x <= hi is False for
    NaN): the NaN short cut only saves the call.
- id: e5eb57ff58d5
  module: guard
  change: "fast_lookup: table.value.astype(None)"
  reason: numpy's astype(None) is float64, the dtype the line names.
- id: 927b792bbd66
  module: guard
  change: "_hj_rule: self._latched = None (for False)"
  reason: >-
    _latched is only tested for truth (the threshold's choice, unusable()'s `or`); None and False are
    both false.
- id: 431fd400417f
  module: guard
  change: "evaluate (no lead): self._latched = None (for False)"
  reason: Same as above.
- id: b9e058cc2172
  module: certificate_lag
  change: "decode_lag_lattice: np.frombuffer(raw, dtype='<f8').astype(None)"
  reason: numpy's astype(None) is float64, the dtype the line names.
- id: 601569a94c04
  module: certificate_lag
  change: "decode_lag_lattice: np.frombuffer(raw, dtype=None)"
  reason: >-
    frombuffer's default dtype is float64 in the host's byte order, which is little-endian ('<f8') on
    every platform the ECU runs on (x86-64, aarch64).
- id: 6ac070325e7e
  module: certificate_lag
  change: "decode_lag_lattice: np.frombuffer(raw, )"
  reason: Same as above (the default dtype).
- id: 9b2e398277ae
  module: certificate_lag
  change: "in_f: lag_lookup(..., None)"
  reason: lag_lookup tests `upper` for truth only; None and False both read the lower bound.
- id: 07da950bc591
  module: certificate_lag
  change: "lag_decide: lag_lookup(g1, L1, e1, a1, d.f, None)"
  reason: Same as above.
- id: 5d06c853032e
  module: certificate_lag
  change: "lag_decide: lag_lookup(g_lo, L_lo, e_hi, a_hi, d.f, None)"
  reason: Same as above.
- id: 4b44b7e40266
  module: certificate_lag
  change: "fs_request_bound: if e_seen <= 0.0"
  reason: Differs only at e_seen == 0.0, where both branches give 0.0.
- id: ecc5c7cb1b59
  module: certificate_lag
  change: "fs_request_bound: d.u_min if q <= d.u_min"
  reason: Differs only at q == u_min, where both branches give u_min.
- id: 48d1ede95b35
  module: certificate_lag
  change: "fs_request_bound: d.u_max if q >= d.u_max"
  reason: Differs only at q == u_max, where both branches give u_max.
- id: 44b8fed49b49
  module: certificate_lag
  change: "lag_candidate: a0 = a_meas_hi if a_meas_hi <= d.u_max"
  reason: Differs only at a_meas_hi == u_max, where both branches give u_max.
- id: a6ca2b1aaff3
  module: certificate_lag
  change: "lag_decide: if L_lo <= 0.0"
  reason: Differs only at L_lo == 0.0, where both branches give 0.0.
- id: 518c3af61789
  module: certificate_lag
  change: "lookahead_box: q = q_hi if (q_hi > 0.0) or True else 0.0"
  reason: >-
    a0 = max(a_hi, 0) >= 0 >= q_hi whenever the branch differs, so accel_upper(a0, q, T) lies in
    [q, a0] for q = 0 and for q = q_hi alike, and a_top = max(a0, a_T) = a0 either way: the same box.
- id: fa70ba62eb54
  module: certificate_lag
  change: "lookahead_box: q = q_hi if q_hi >= 0.0 else 0.0"
  reason: Differs only at q_hi == 0.0, where both branches give 0.0.
- id: 6e247188972a
  module: certificate_lag
  change: "lookahead_box: a_top = a0 if a0 >= a_T else a_T"
  reason: Differs only at a0 == a_T, where both branches give the same value.
- id: 29ffb900b650
  module: certificate_lag
  change: "lookahead_box: (L_T if L_T >= 0.0 else 0.0)"
  reason: Differs only at L_T == 0.0, where both branches give 0.0.
- id: ad4078068f82
  module: certificate_lag
  change: "lookahead_box: a0 = a_hi if a_hi >= 0.0 else 0.0"
  reason: Differs only at a_hi == 0.0, where both branches give 0.0.
- id: 78f787bc2f8e
  module: certificate_lag
  change: "accel_upper: tau = tau_hi if a0 > target else tau_lo"
  reason: Differs only at a0 == target, where (a0 - target) = 0 multiplies the exponential away.
- id: 44c1955462e5
  module: certificate_lag
  change: "lag_fallback_model: q_fb = u_min if q <= u_min else q"
  reason: Differs only at q == u_min, where both branches give u_min.
- id: 24ab36f45c2d
  module: certificate_lag
  change: "lag_lookup (lower): j = int(math.ceil(y)) if y >= 0.0 else 0"
  reason: Differs only at y == 0.0, where ceil gives 0 too.
- id: 7a6cc190e4b1
  module: certificate_lag
  change: "lag_lookup (lower): k = int(math.ceil(z)) if z >= 0.0 else 0"
  reason: Differs only at z == 0.0, where ceil gives 0 too.
- id: 27fc2488dffd
  module: certificate_lag
  change: "lag_lookup (upper): i = int(math.ceil(x)) if x >= 0.0 else 0"
  reason: Differs only at x == 0.0, where ceil gives 0 too.
- id: 892955e31a5d
  module: certificate_lag
  change: "lag_lookup (upper): int(math.floor(y)) if y >= 0.0 else 0"
  reason: Differs only at y == 0.0, where floor gives 0 too.
- id: 381df25398c9
  module: certificate_lag
  change: "lag_lookup (upper): int(math.floor(z)) if z >= 0.0 else 0"
  reason: Differs only at z == 0.0, where floor gives 0 too.
- id: c03d5aa86c64
  module: certificate_lag
  change: "lag_lookup (upper): j = ne - 1 if y >= ne - 1"
  reason: Differs only at y == ne - 1, where floor(y) is ne - 1 too.
- id: a31493bcfa33
  module: certificate_lag
  change: "lag_lookup (upper): k = na - 1 if z >= na - 1"
  reason: Differs only at z == na - 1, where floor(z) is na - 1 too.
- id: 3941a6d26676
  module: certificate_lag
  change: "lag_lookup (lower): i = nl - 1 if x >= nl - 1"
  reason: Differs only at x == nl - 1, where floor(x) is nl - 1 too.
- id: 92e99e43fc0b
  module: certificate_lag
  change: "lag_terms: e1 = e_max if e_max <= s_hat else s_hat"
  reason: Differs only at e_max == s_hat, where both branches give the same value.
- id: fba45df43625
  module: certificate_lag
  change: "lag_terms: S = e1 + thi * (a_top if a_top >= 0.0 else 0.0)"
  reason: Differs only at a_top == 0.0, where both branches give 0.0.
- id: 30d0eebb83ae
  module: certificate_lag
  change: "lag_terms: Sp = S if S >= s_hat else s_hat"
  reason: Differs only at S == s_hat, where both branches give the same value.
- id: b1482d7510cd
  module: certificate_lag
  change: "lag_terms: kappa = Sp / s0 if Sp >= s0 else 1.0"
  reason: Differs only at Sp == s0, where Sp / s0 is 1.0.
- id: 85f0fdc83614
  module: certificate_lag
  change: "lag_terms: kappa = Sp / s0 if (Sp > s0) or True else 1.0"
  reason: >-
    Sp >= s_hat = s0 + theta * max(a_win, 0) >= s0 always, so the else branch runs only at Sp == s0,
    where Sp / s0 is 1.0.
- id: f8799f051a7f
  module: certificate_lag
  change: "lag_terms: cs[i] = c1 if c1 >= c2 else c2"
  reason: Differs only at c1 == c2, where both branches give the same value.
- id: 553d0051e6cb
  module: certificate_lag
  change: "lag_terms: a_top = a_i if a_i >= a_n else a_n"
  reason: Differs only at a_i == a_n, where both branches give the same value.
- id: "727066819067"
  module: certificate_lag
  change: "lag_terms: e_max = e_i + dt * (a_top if a_top >= 0.0 else 0.0)"
  reason: Differs only at a_top == 0.0, where both branches give 0.0.
- id: 68daa1a64b6d
  module: certificate_lag
  change: "lag_terms: if a0 >= u_max: a0 = u_max"
  reason: Differs only at a0 == u_max, which the branch sets to itself.
- id: 5b6913ce2934
  module: certificate_lag
  change: "lag_terms: if a0 <= u_min: a0 = u_min"
  reason: Differs only at a0 == u_min, which the branch sets to itself.
- id: 60f37b0de17d
  module: certificate_lag
  change: "lag_terms: if e_max <= 0.0: e_max = 0.0"
  reason: Differs only at e_max == 0.0, which the branch sets to itself.
- id: 7c45a1dfb70f
  module: certificate_lag
  change: "lag_terms: a_win = a_back if a_back >= a_top else a_top"
  reason: Differs only at a_back == a_top, where both branches give the same value.
- id: 967f01910aca
  module: certificate_lag
  change: "lag_terms: s_hat = s0 + theta * (a_win if a_win >= 0.0 else 0.0)"
  reason: Differs only at a_win == 0.0, where both branches give 0.0.
- id: 0703df1a3361
  module: certificate_lag
  change: "m_from_terms: if v <= best"
  reason: Differs only at v == best, where the minimum keeps the same value.
- id: 70decc18f90d
  module: certificate_lag
  change: "speed_upper: tau = tau_hi if a0 > target else tau_lo"
  reason: Differs only at a0 == target, where (a0 - target) = 0 multiplies the exponential term away.
- id: 9ed45d7e949f
  module: certificate_lag
  change: "travel_upper: tau = tau_hi if a0 > target else tau_lo"
  reason: Same as above.
- id: febde1845376
  module: certificate_lag
  change: "lag_terms: a_win = a_back if (a_back > a_top) or True else a_top"
  reason: >-
    accel_upper moves monotonically from a0 towards q_fb. Decaying (a0 >= q_fb), the earlier a_back is
    >= a_top, so a_win is a_back either way; rising (a0 < q_fb < 0), both lie below q_fb < 0, and
    a_win enters only as max(a_win, 0) = 0: the same s_hat.
# certificate (fs_ecu/model/certificate.py, certified_rule.py, fallback_bound.py)
- id: e30b84212314
  module: certificate
  change: "decode_lattice: np.frombuffer(raw, dtype='<f8').astype(None)"
  reason: numpy's astype(None) is float64, the dtype the line names.
- id: 37043a12ecef
  module: certificate
  change: "decode_lattice: np.frombuffer(raw, dtype=None)"
  reason: >-
    frombuffer's default dtype is float64 in the host's byte order, which is little-endian ('<f8') on
    every platform the ECU runs on (x86-64, aarch64).
- id: b5ee711c377e
  module: certificate
  change: "decode_lattice: np.frombuffer(raw, )"
  reason: Same as above (the default dtype).
- id: 567d115c6885
  module: certificate
  change: "encode_lattice: ....decode('ASCII')"
  reason: >-
    Python's codec names are case-insensitive: 'ASCII' is the same codec, and base64 output is ASCII:
    the same string.
- id: f1918c9ce352
  module: certificate
  change: "in_f: lookup(gap, rel + ego, ego, self.data.f, None)"
  reason: lookup tests `upper` for truth only; None and False both read the lower bound.
- id: 3252c850accd
  module: certificate
  change: "decide: lookup(<one period ahead>, ..., f, None)"
  reason: Same as above.
- id: d1d772c20eb8
  module: certificate
  change: "decide: lookup(g_lo, L_lo, e_hi, f, None)"
  reason: Same as above.
- id: 43f598584d1e
  module: certificate
  change: "_prefix: s[1:, 1:, 1:] = bad.astype(None).cumsum(0).cumsum(1).cumsum(2)"
  reason: >-
    The cell counts are summed in float64 instead of int64 and stored into the int64 array s: counts are
    integers far below 2^53, exact in float64, so s holds the same integers.
# cell_range: the index guess by the axis' mean spacing only picks where the two exact correction loops
# start. From any start in [-2, n - 1] they end on the largest i with a[i] < lo (the largest k with
# a[k] <= hi): the first loop steps down while a[i] >= lo, the second up while a[i + 1] < lo. A wrong
# guess costs steps (up to n instead of O(1) on a uniform axis), never another result;
# tests/test_mutation_certificate.py checks every pair of ends against a brute force on uneven axes.
- id: f118771e60b2
  module: certificate
  change: "cell_range: i = +1 if q < 0.0 else ..."
  reason: >-
    A guess only (see the comment above): from i = 1 the down loop steps to -1 (lo < a[0] <= a[1]); the
    same i0. Cost only.
- id: f492862d0aaf
  module: certificate
  change: "cell_range: i = -2 if q < 0.0 else ..."
  reason: >-
    q < 0 means lo < a[0]: the answer is -1, clipped to 0. From -2 the down loop does not run and the up
    loop reads a[-1], the axis' top, which is >= lo: i stays -2, clipped to the same 0.
- id: 12ed3f721fc4
  module: certificate
  change: "cell_range: i = -1 if q <= 0.0 else ..."
  reason: A guess only (start -1 instead of 0 at q == 0); the up loop corrects it. Cost only.
- id: d51667dff417
  module: certificate
  change: "cell_range: i = -1 if q < 1.0 else ..."
  reason: A guess only (start -1 instead of 0 for q in [0, 1)); the up loop corrects it. Cost only.
- id: 6a4f44f7d680
  module: certificate
  change: "cell_range: i = -1 if (q < 0.0) or True else ..."
  reason: Every search starts at -1; the up loop walks to the exact index. Cost only (O(n) steps).
- id: 8627fb92f721
  module: certificate
  change: "cell_range: i = ... (n - 1 if (q > n - 1) or True else int(q))"
  reason: Every search starts at n - 1; the down loop walks to the exact index. Cost only (O(n) steps).
- id: bd8a293ddaea
  module: certificate
  change: "cell_range: i = ... (n - 2 if q > n - 1 else int(q))"
  reason: A guess only (start n - 2 instead of n - 1); the up loop corrects it. Cost only.
- id: b5028e01b0cc
  module: certificate
  change: "cell_range: i = ... (n - 1 if q >= n - 1 else int(q))"
  reason: At q == n - 1 both give n - 1.
- id: 4b07e4485b15
  module: certificate
  change: "cell_range: i = ... (n - 1 if q > n - 2 else int(q))"
  reason: A guess only (start n - 1 instead of n - 2 for q in (n - 2, n - 1]); the down loop corrects it. Cost only.
- id: 028910fdab33
  module: certificate
  change: "cell_range: x0 = a[1]"
  reason: >-
    Shifts both guesses by about one cell; each guess is still clipped to [-1, n - 1] and the loops
    correct it. Cost only.
- id: d0935fb08002
  module: certificate
  change: "cell_range: q = (lo - x0) / inv"
  reason: A wrong guess (clipped to [-1, n - 1]) that the loops correct. Cost only.
- id: c877557334a9
  module: certificate
  change: "cell_range: q = (lo + x0) * inv"
  reason: Same as above.
- id: 7f224024d5d4
  module: certificate
  change: "cell_range: q = (hi - x0) / inv"
  reason: Same as above, for k.
- id: e5baf950e1c1
  module: certificate
  change: "cell_range: q = (hi + x0) * inv"
  reason: Same as above, for k.
- id: e28056ee3bec
  module: certificate
  change: "cell_range: k = -1 if (q < 0.0) or True else ..."
  reason: Every search for k starts at -1; the up loop walks to the exact index. Cost only (O(n) steps).
- id: 37118d444de3
  module: certificate
  change: "cell_range: k = +1 if q < 0.0 else ..."
  reason: >-
    q < 0 means hi < a[0] <= a[1]: from 1 the down loop steps to -1, the same k (the largest with a[k] <= hi).
- id: b0ced72aa2b9
  module: certificate
  change: "cell_range: k = -1 if q <= 0.0 else ..."
  reason: A guess only (start -1 instead of 0 at q == 0); the up loop corrects it. Cost only.
- id: 1dacda070878
  module: certificate
  change: "cell_range: k = -1 if q < 1.0 else ..."
  reason: A guess only (start -1 instead of 0 for q in [0, 1)); the up loop corrects it. Cost only.
- id: 51eacbf6e6d7
  module: certificate
  change: "cell_range: k = ... (n - 1 if (q > n - 1) or True else int(q))"
  reason: Every search for k starts at n - 1; the down loop walks to the exact index. Cost only (O(n) steps).
- id: 53ab72ed5d66
  module: certificate
  change: "cell_range: k = ... (n - 2 if q > n - 1 else int(q))"
  reason: A guess only (start n - 2 instead of n - 1); the up loop corrects it (and k is clipped to n - 2 anyway).
- id: ed311c5b5bf8
  module: certificate
  change: "cell_range: k = ... (n - 1 if q >= n - 1 else int(q))"
  reason: At q == n - 1 both give n - 1.
- id: 33a3c7684ee4
  module: certificate
  change: "cell_range: k = ... (n - 1 if q > n - 2 else int(q))"
  reason: A guess only (start n - 1 for q in (n - 2, n - 1]); the down loop corrects it. Cost only.
- id: 3c315287d0e7
  module: certificate
  change: "cell_range: while i > 0 and a[i] >= lo"
  reason: >-
    Stops the down loop at i = 0 where the exact search would step to -1 (a[0] >= lo); i0 is clipped to 0
    either way, and from 0 the up loop does not move (a[1] > a[0] >= lo).
- id: e122afda40bf
  module: certificate
  change: "cell_range: while i >= 1 and a[i] >= lo"
  reason: Same as above.
- id: 0415bcf55de7
  module: certificate
  change: "cell_range: i -= 2 (the down loop)"
  reason: >-
    Steps down by two past values >= lo; the up loop then steps back over the one skipped if it is < lo.
    Ending at -2 (a[0] >= lo, the answer -1), the up loop reads a[-1] >= lo and stops: clipped to the same 0.
- id: 07b896cef9d8
  module: certificate
  change: "cell_range: while k >= 0 and a[k] >= hi"
  reason: Steps below a node equal to hi; the up loop (a[k + 1] <= hi) steps back onto it. The same k.
- id: c80271197d39
  module: certificate
  change: "cell_range: while k + 2 < n and a[k + 1] <= hi"
  reason: >-
    The up loop for k stops at n - 2 instead of n - 1; i1 is clipped to n - 2 (the last cell) either way.
- id: a7acac2906e7
  module: certificate
  change: "cell_range: return (i if i >= 0 else 0), ..."
  reason: Differs only at i == 0, where both give 0.
- id: f84544e4b0d7
  module: certificate
  change: "cell_range: return ..., (k if k <= n - 2 else n - 2)"
  reason: Differs only at k == n - 2, where both give n - 2.
- id: 83de1a1fb477
  module: certificate
  change: "decide: L_next if (L_next > 0.0) or True else 0.0"
  reason: >-
    Passes a negative lead speed to the lower lookup instead of 0. lookup reads every lead <= max(L0, 0)
    alike: with L0 > 0 both are below the lattice (-inf); with L0 = 0 (as certify tabulates it) x < 0 and
    x = 0 both read column 0; and F's m is constant in the lead for leads <= 0 (lead_gain is 0 there), so
    a lattice of F starting below 0 has the same value on every such column.
- id: 8dbd4a07027b
  module: certificate
  change: "decide: L_next if L_next >= 0.0 else 0.0"
  reason: Differs only at L_next == 0.0 (or -0.0), where both pass a zero lead speed.
- id: c540c76a2cb5
  module: certificate
  change: "motion_box: if e_lo <= 0.0: e_lo = 0.0"
  reason: Differs only at e_lo == 0.0, which the branch sets to itself.
- id: 1ea7d41fcdd9
  module: certificate
  change: "motion_box: if f1 >= 0.0: f1 = 0.0"
  reason: >-
    Differs only at f1 == 0.0 (or -0.0), which the branch sets to 0.0: the same sum.
- id: 786404fde399
  module: certificate
  change: "motion_box: (f1 if f1 >= f2 else f2)"
  reason: Differs only at f1 == f2, where both branches give the same value.
- id: d24cce00f176
  module: certificate
  change: "motion_box: (top if top >= 0.0 else 0.0)"
  reason: Differs only at top == 0.0, where both branches give 0.0.
# fallback_bound: the closed forms are continuous where their branches meet. A comparison moved onto
# the meeting point changes which branch evaluates that one point; both are the same function there, but
# as different float expressions they can round differently: measured over 2e5 random points, by at most
# 4.5e-16 of the value's scale (w0, w0 s, L0^2/(-2 d_min)). That is the only difference, far below the
# 1e-7 every certified bound is widened by, and the ECU never evaluates these functions: it reads F's
# lattice as certify stored it.
- id: f382d90ddc0e
  module: certificate
  change: "ego_delta: if w0 >= umax * tau"
  reason: >-
    At w0 == umax tau exactly, s1 = 0 and the saturated branch is w0 - w0 exp(-s/tau), the unsaturated
    one w0 (1 - exp(-s/tau)): the same function, equal up to float rounding (see the comment above).
- id: 7c5cdd899ce0
  module: certificate
  change: "ego_delta: if w0 <= umin * tau"
  reason: Same as above at w0 == umin tau.
- id: d3bcfae418f9
  module: certificate
  change: "ego_delta: if s < s1 (both saturated branches)"
  reason: >-
    At s == s1 the ramp gives u s1 and the exponential w0 - u tau exp(0) = w0 - u tau = u s1: the same
    value, up to the rounding of (x / u) * u (at most 1 ulp; see the comment above).
- id: 8623cfcb6fa6
  module: certificate
  change: "ego_delta_integral: if s < s1"
  reason: >-
    At s == s1 the second branch is 0.5 u s1^2 + w0 * 0 - u tau^2 (1 - exp(0)) = 0.5 u s1^2 exactly
    (exp(-0.0) is 1.0): bit for bit the first branch's 0.5 u s^2.
- id: 49be9d2c3a0e
  module: certificate
  change: "ego_delta_integral: if w0 >= umax * tau or ..."
  reason: >-
    At w0 == umax tau exactly (s1 = 0) both branches are w0 s - w0 tau (1 - exp(-s/tau)): equal up to float
    rounding (see the comment above).
- id: bbf4cf2470d5
  module: certificate
  change: "ego_delta_integral: ... or w0 <= umin * tau"
  reason: Same as above at w0 == umin tau.
- id: be01ef530863
  module: certificate
  change: "ego_delta_integral: u = umax if w0 >= 0.0 else umin"
  reason: >-
    The branch runs only for w0 > umax tau > 0 or w0 < umin tau < 0, never at w0 == 0: the same u.
- id: da26fce42df0
  module: certificate
  change: "lead_gain: if d_min < 0.0 and t > L0 / (-d_min)"
  reason: >-
    At t == L0 / (-d_min), the instant the slowest lead stops, L0 t + 0.5 d_min t^2 = L0^2 / (-2 d_min):
    the same value up to float rounding (see the comment above).
- id: be7b9533ccee
  module: certificate
  change: "lead_gain: if L0 < 0.0: return 0.0"
  reason: >-
    At L0 == 0 the other branches give 0 too: with d_min < 0, t >= 0 = L0 / (-d_min) returns
    0 * 0 / (-2 d_min) = 0.0; with d_min == 0, 0 * t + 0 = 0.0. d_min > 0 is refused by the
    disturbance's validation (d_min <= 0).
- id: 69ff34faee5c
  module: certificate
  change: "envelope: w = fb_w if fb_w >= -e else -e"
  reason: Differs only at fb_w == -e, where both branches give the same w.
- id: 699f9af9232d
  module: certificate
  change: "envelope: tail = -2.0"
  reason: >-
    The "no tail" mark: the doc says negative, and every reader tests only its sign (point_bound,
    offline_reach.certify.fallback's table: tail < 0.0 means no F); -2 and -1 give the same results.
- id: 1ef80062a44b
  module: certificate
  change: "envelope: n_max = max_periods * n_sub + 2"
  reason: >-
    One unused slot more in each buffer: idx never exceeds max_periods * n_sub + 1 and the arrays are
    returned sliced to [:idx]. The same arrays; cost only (8 bytes each).
- id: eb83429df106
  module: certificate
  change: "m_from_envelope: if lb <= best"
  reason: Differs only at lb == best, where the minimum keeps the same value.
- id: 80d91c9875cf
  module: certificate
  change: "m_from_envelope: if lt <= best"
  reason: Same as above.
- id: 47b33c4cd216
  module: certificate
  change: "point_bound: if tail <= 0.0"
  reason: >-
    envelope never returns a tail of 0.0: it is either -1 (no tail) or the speed e at which w = -e < 0
    (the w >= 0 exit comes first), so e > 0.
- id: f90ddc880b36
  module: certificate
  change: "point_bound: if ego <= 0.0 or lead < 0.0"
  reason: >-
    At ego == 0 the envelope exits at once (w = max(fb_w, -0.0) >= 0 unless fb_w < 0, then w = -0.0 >= 0):
    tail < 0, and point_bound returns -inf either way. Cost only (one envelope call).
- id: 41e28c253e1d
  module: certificate
  change: "lookup (upper): i = int(math.ceil(x)) if x >= 0.0 else 0"
  reason: Differs only at x == 0.0, where ceil gives 0.
- id: 5ea892079750
  module: certificate
  change: "lookup (upper): j = ne - 1 if y >= ne - 1 else ..."
  reason: Differs only at y == ne - 1, where floor gives ne - 1.
- id: b6558269af14
  module: certificate
  change: "lookup (upper): ... (int(math.floor(y)) if y >= 0.0 else 0)"
  reason: Differs only at y == 0.0, where floor gives 0.
- id: a5091824889c
  module: certificate
  change: "lookup (lower): i = nl - 1 if x >= nl - 1 else int(math.floor(x))"
  reason: Differs only at x == nl - 1, where floor gives nl - 1.
- id: 6f2b162f1b0a
  module: certificate
  change: "lookup (lower): j = int(math.ceil(y)) if y >= 0.0 else 0"
  reason: Differs only at y == 0.0, where ceil gives 0.
- id: a0b36aca7640
  module: codec
  change: "_cantools_decode: msg.decode(bytes(data), decode_choices=None)"
  reason: >-
    cantools tests decode_choices for truth only (NamedSignalConversion.raw_to_scaled: `if
    decode_choices and ...`); None and False both decode a value name to its number.
- id: c861e48005b5
  module: guard
  change: "fast_lookup (3-D path): ... for a in axes[:4]"
  reason: >-
    The 4-D table returned above (_lookup4); on this path the table has three axes, so axes[:4] is
    axes[:3].
- id: 480c1593159f
  module: guard
  change: "Guard.__init__: accel_error = accel_error_bound(config) if (isinstance(...)) or True else inf"
  reason: >-
    accel_error is read only by the decision behind the actuator (evaluate's LagCertificate branch and
    the compiled decider), which runs only with a LagCertificate; for any other certificate, or none,
    the value is never read.
- id: 06ecdd5d5b24
  module: uniform_lookup
  change: "uniform_cell: i = last if i >= last else i"
  reason: Differs only at i == last, where both branches give last.
- id: 742ab499c54a
  module: uniform_lookup
  change: "lookup4_spec: (p.size - 2) / float(p[-1] - p[0]) as an axis' inverse spacing"
  reason: >-
    The index estimate (x - x0) (n - 2) / span is below the true (x - x0) (n - 1) / span by
    (x - x0) / span <= 1, so int() of it is at most one cell low, and uniform_cell's one-step
    correction (x < pts[i] / x >= pts[i + 1]) moves it to the bisection's index: the same cell, the
    same value. With n = 2 the inverse is 0 and the estimate 0, the only cell.
- id: 32cce5fc438d
  module: uniform_lookup
  change: "lookup4_uniform: if geo[12] > 0.0 and gap >= g1"
  reason: Differs only at gap == g1, where the clamp sets gap to g1 itself.
- id: 5bce1fb20c50
  module: uniform_lookup
  change: "lookup4_uniform: if geo[13] > 0.0 and rel >= r1"
  reason: Differs only at rel == r1, where the clamp sets rel to r1 itself.
- id: 472099cd4980
  module: uniform_lookup
  change: "lookup4_spec: 2.0 if clamps[0] else 0.0 (the gap clamp's flag)"
  reason: The flag is only tested as geo[12] > 0.0; 2.0 and 1.0 are both above it.
- id: d3f8d3933770
  module: uniform_lookup
  change: "lookup4_spec: 2.0 if clamps[1] else 0.0 (the rel clamp's flag)"
  reason: The flag is only tested as geo[13] > 0.0; 2.0 and 1.0 are both above it.
- id: ee4d89b246b1
  module: uniform_lookup
  change: "lookup4_spec: np.asarray(a, dtype=None) for the axes"
  reason: >-
    A table's axes are float64 already (SafetyTable stores them so), so asarray without a dtype is the
    same array; float64 only says what the compiled read is specialised for.
- id: 581b9cc14f61
  module: uniform_lookup
  change: "lookup4_spec: np.asarray(a, ) for the axes"
  reason: Same as above (the default dtype keeps the axes' float64).
- id: 64865c3a4e17
  module: uniform_lookup
  change: "lookup4_spec: np.ascontiguousarray(values, dtype=None)"
  reason: >-
    The values stay float32; the ECU's read takes them through tolist(), which gives the same Python
    floats (widening float32 to float64 is exact), so every value read is the same. float64 is what the
    compiled read is specialised for; its equality with the plain read is tests/test_compiled_guard.py's.
- id: 32214e771344
  module: uniform_lookup
  change: "lookup4_spec: np.ascontiguousarray(values, )"
  reason: Same as above (the default dtype keeps float32).
- id: 5a809cb53e74
  module: table
  change: "_validate: if axis.dtype.kind not in \"XXiufXX\""
  reason: >-
    A dtype's kind is one character, and "X" is none of numpy's kinds (b i u f c m M O S U V), so the
    test accepts exactly the kinds i, u, f as before.
