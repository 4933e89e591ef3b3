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
