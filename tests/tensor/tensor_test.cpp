#include "tamr/tensor/tensor.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tamr/tensor/norms.hpp"

namespace tamr {
namespace {

TEST(Tensor, ElementsAreColumnMajorWithTheFirstIndexFastest) {
    Tensor<float> t{3, 4, 5};
    for (std::size_t i = 0; i < t.numel(); ++i) t.data()[i] = static_cast<float>(i);
    EXPECT_EQ(t(2, 0, 0), 2.f);
    EXPECT_EQ(t(0, 1, 0), 3.f);
    EXPECT_EQ(t(1, 2, 3), static_cast<float>(1 + 3 * (2 + 4 * 3)));
    const std::size_t index[] = {2, 3, 4};
    EXPECT_EQ(t.view().at(index), static_cast<float>(t.numel() - 1));
}

TEST(Tensor, OrderFourTensorsWork) {
    Tensor<double> t{2, 3, 4, 5};
    t(1, 2, 3, 4) = 7.0;
    EXPECT_EQ(t.data()[t.numel() - 1], 7.0);
    EXPECT_EQ(t.order(), 4u);
}

TEST(TensorView, SubBoxSharesMemoryAndWalksInColumnMajorOrder) {
    Tensor<float> t{5, 4, 3};
    const std::size_t begin[] = {1, 1, 1}, extent[] = {3, 2, 2};
    TensorView<float> box = t.view().sub_box(begin, extent);
    EXPECT_FALSE(box.is_contiguous());
    box.fill(2.f);
    EXPECT_EQ(t(1, 1, 1), 2.f);
    EXPECT_EQ(t(3, 2, 2), 2.f);
    EXPECT_EQ(t(0, 1, 1), 0.f);
    EXPECT_EQ(t(4, 2, 2), 0.f);
    EXPECT_DOUBLE_EQ(squared_norm<float>(t.view()), 4.0 * 12);
    // for_each on the strided view visits (x fastest) the same elements element access does.
    std::size_t i = 0;
    for (std::size_t z = 0; z < 2; ++z)
        for (std::size_t y = 0; y < 2; ++y)
            for (std::size_t x = 0; x < 3; ++x) box(x, y, z) = static_cast<float>(i++);
    std::vector<float> walked;
    box.for_each([&](float& v) { walked.push_back(v); });
    for (std::size_t k = 0; k < walked.size(); ++k) EXPECT_EQ(walked[k], static_cast<float>(k));
}

TEST(TensorView, SubBoxOutsideTheTensorIsRejected) {
    Tensor<float> t{4, 4, 4};
    const std::size_t begin[] = {2, 0, 0}, extent[] = {3, 1, 1};
    EXPECT_THROW(t.view().sub_box(begin, extent), InvalidArgument);
}

TEST(TensorView, ViewsOfExternalMemoryAndCopyConvert) {
    std::vector<double> memory(24);
    for (std::size_t i = 0; i < memory.size(); ++i) memory[i] = 0.5 * static_cast<double>(i);
    TensorView<const double> external(memory.data(), Shape{2, 3, 4});
    const Tensor<float> converted = Tensor<float>::from(external);
    EXPECT_EQ(converted(1, 2, 3), 11.5f);
    const std::size_t begin[] = {1, 0, 2}, extent[] = {1, 3, 2};
    const Tensor<double> box = Tensor<double>::from(external.sub_box(begin, extent));
    EXPECT_EQ(box.shape(), (Shape{1, 3, 2}));
    EXPECT_EQ(box(0, 2, 1), external(1, 2, 3));
    Tensor<float> wrong{2, 2};
    EXPECT_THROW((copy<float, double>(external, wrong.view())), InvalidArgument);
}

TEST(Tensor, ReshapeKeepsElementsAndRejectsOtherCounts) {
    Tensor<float> t{2, 6};
    t(1, 5) = 3.f;
    t.reshape(Shape{3, 4});
    EXPECT_EQ(t(2, 3), 3.f);
    EXPECT_THROW(t.reshape(Shape{5, 5}), InvalidArgument);
}

TEST(Norms, FrobeniusInnerProductAndDistance) {
    Tensor<double> a{2, 2}, b{2, 2};
    a(0, 0) = 3;
    a(1, 1) = 4;
    b(0, 0) = 1;
    b(1, 1) = 2;
    EXPECT_DOUBLE_EQ(frobenius_norm<double>(a.view()), 5.0);
    EXPECT_DOUBLE_EQ(inner_product<double>(a.view(), b.view()), 11.0);
    EXPECT_DOUBLE_EQ((distance<double, double>(a.view(), b.view())), std::sqrt(8.0));
    Tensor<double> c{4};
    EXPECT_THROW(inner_product<double>(a.view(), c.view()), InvalidArgument);
}

}  // namespace
}  // namespace tamr
