"""Every graph test runs on a ROS_DOMAIN_ID claimed for it (test/conftest.py, runtime/domains.py)."""

import pytest

from ftx8_interfaces_py.runtime import domains
from ftx8_interfaces_py.runtime.domains import is_claimed


@pytest.mark.graph
def test_graph_tests_get_a_claimed_domain(ros_domain, ros_domains):
    other = ros_domains()
    assert domains.DOMAIN_MIN <= ros_domain <= domains.DOMAIN_MAX and other != ros_domain
    assert is_claimed(ros_domain) and is_claimed(other)
