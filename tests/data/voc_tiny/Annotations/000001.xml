<annotation>
  <folder>VOC</folder>
  <filename>000001.jpg</filename>
  <size><width>48</width><height>64</height><depth>3</depth></size>
  <segmented>0</segmented>
</annotation>
