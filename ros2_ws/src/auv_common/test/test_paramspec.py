"""The parameter-table type: defaults, coercion to the default's type, the one-line error."""

import pytest

from auv_common.checks import positive
from auv_common.errors import ParameterError
from auv_common.paramspec import Param, coerce, defaults

SPEC = {'dt': Param(0.1, 'lockstep period [s]', positive),
        'names': Param(['auv0'], 'fleet names'),
        'realtime': Param(False, 'pace by the wall clock')}


def test_defaults_are_the_tables_defaults_by_name():
    assert defaults(SPEC) == {'dt': 0.1, 'names': ['auv0'], 'realtime': False}


def test_a_value_takes_its_defaults_type():
    assert coerce('dt', 1, 0.1) == 1.0 and isinstance(coerce('dt', 1, 0.1), float)
    assert coerce('names', ('a', 'b'), ['auv0']) == ['a', 'b']
    assert coerce('names', None, ['auv0']) == []            # '-p names:=[]'
    assert coerce('dt', None, 0.1) == 0.1


@pytest.mark.parametrize(('value', 'default'), [(True, 0.1), ('1', 0.1), (1.5, 3), (1, False),
                                                (3, 'x'), (1.0, [0.0])])
def test_a_value_of_another_type_is_refused_naming_the_parameter(value, default):
    with pytest.raises(ParameterError) as err:
        coerce('p', value, default)
    assert 'p' in str(err.value) and type(default).__name__ in str(err.value)
