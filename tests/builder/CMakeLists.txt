geneatlas_add_test(builder_test SOURCES builder_test.cpp DEPS geneatlas::builder ZLIB::ZLIB)
