<?xml version="1.0"?>
<opencv_storage>
<M1 type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>1200. 0. 640. 0. 1200. 480. 0. 0. 1.</data></M1>
<D1 type_id="opencv-matrix"><rows>1</rows><cols>5</cols><dt>d</dt>
  <data>0.01 -0.02 0. 0. 0.</data></D1>
<M2 type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>1200. 0. 640. 0. 1200. 480. 0. 0. 1.</data></M2>
<D2 type_id="opencv-matrix"><rows>1</rows><cols>4</cols><dt>f</dt>
  <data>0. 0. 0. 0.</data></D2>
<R type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>1. 0. 0. 0. 1. 0. 0. 0. 1.</data></R>
<T type_id="opencv-matrix"><rows>3</rows><cols>1</cols><dt>d</dt>
  <data>-100. 0. 0.</data></T>
<image_width>1280</image_width>
<image_height>960</image_height>
</opencv_storage>
