"""The ceiling's two parts: the operation count and the matrix-multiply rate."""

import pytest
import torch

from lerobot_dextac.bench.compute_ceiling import count_gflop, gemm_gflops


def test_count_gflop_counts_a_matrix_product_and_its_backward():
    a = torch.randn(64, 32, requires_grad=True)
    b = torch.randn(32, 16)
    assert count_gflop(lambda: a @ b) == pytest.approx(2 * 64 * 32 * 16 / 1e9)
    # Backward of a @ b with only a requiring grad: one more product of the same size (grad @ b.T).
    assert count_gflop(lambda: (a @ b).sum().backward()) == pytest.approx(2 * 2 * 64 * 32 * 16 / 1e9)


def test_count_gflop_counts_convolutions():
    conv = torch.nn.Conv2d(3, 8, 3, padding=1, bias=False)
    x = torch.randn(2, 3, 10, 12)
    # 2 operations per multiply-add: batch x out channels x pixels x (in channels x 3 x 3).
    assert count_gflop(lambda: conv(x)) == pytest.approx(2 * 2 * 8 * 10 * 12 * 3 * 9 / 1e9)


def test_gemm_rate_is_a_positive_rate_in_the_asked_type():
    assert gemm_gflops(torch.float32, n=128, repeats=2) > 0
